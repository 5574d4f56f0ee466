// Pairwise registration on two rendered rail frames 5 cm apart (0.1 m/s at 2 FPS), and on two
// road frames 8 cm apart (the road rig at 0.4 m/s, 5 FPS, where only ours' color term fixes the
// motion along the road: BM_Road*), every
// method on the same frames from the same start: ours (projective point-to-plane, both cameras
// jointly), PCL's point-to-plane ICP, GICP and NDT, Open3D's point-to-plane ICP and GICP, and
// the thesis pipeline (SIFT + RANSAC -> PCL ICP -> PCL NDT). Each iteration is what the pipeline pays per frame pair: the source
// frame's preparation (organised cloud, normals) and the method's own work (PCL: voxel grid of
// both clouds, search structures) to the pose. Counters: the error against the true pose.
//   build/bench/registration_benchmark [--benchmark_repetitions=5]
#include <benchmark/benchmark.h>
#include <tbb/global_control.h>

#include "bench/Open3dPeers.hpp"
#include "core/ColorRegistration.hpp"
#include "core/PeerRegistration.hpp"
#include "core/Pipeline.hpp"
#include "core/Registration.hpp"
#include "scenes/RailWorld.hpp"
#include "scenes/RoadWorld.hpp"
#include "sim/KinectV2Model.hpp"
#include "sim/RailRig.hpp"
#include "sim/RoadRig.hpp"

namespace scanbench {
namespace {

struct Pair {
  RigCalibration rig;
  RigFrame source_frame;
  RigView source, target;
  Eigen::Isometry3d T_target = Eigen::Isometry3d::Identity();
  Eigen::Isometry3d T_source = Eigen::Isometry3d::Identity();
  Eigen::Isometry3d init = Eigen::Isometry3d::Identity();
};

/// The rig's depth frames at cart pose T, each with its color registered to depth, as the
/// dataset reader gives them.
RigFrame renderRig(const World& world, const RayCaster& caster, const KinectV2Model& sensor,
                   const RigCalibration& rig, const Eigen::Isometry3d& T, int k) {
  const KinectColorOptions& co = sensor.options().color;
  RigFrame f;
  for (std::size_t c = 0; c < rig.cameras.size(); ++c) {
    const Eigen::Isometry3d T_world_cam = T * rig.cameras[c].T_cart_cam;
    Frame fr = sensor.render(caster, world, T_world_cam, k, int(c), 3, k * 4 + c);
    fr.color = sensor.renderColor(caster, world, T_world_cam, T_world_cam, 3, k * 4 + c);
    fr.bgr = registerColorToDepth(fr.depth_m, rig.cameras[c].intrinsics, fr.color,
                                  ColorCameraCalibration{co.intrinsics, co.T_depth_color()});
    f.frames.push_back(std::move(fr));
  }
  return f;
}

const Pair& pair() {
  static const Pair p = [] {
    RailWorldOptions o;
    o.seed = 21;
    o.length_m = 3.0;
    const World world = buildRailWorld(o);
    const RayCaster caster(world.mesh);
    const KinectV2Model sensor{KinectV2Options{}};
    Pair p;
    p.rig.cameras = railRigCameras(world.rail, RailRigOptions{}, KinectV2Options{}.intrinsics);
    auto cart = [&](double x) {
      Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
      T.translation() = Eigen::Vector3d(x, 0, world.rail.rail_top_z_m);
      return T;
    };
    auto render = [&](const Eigen::Isometry3d& T, int k) { return renderRig(world, caster, sensor, p.rig, T, k); };
    p.T_target = cart(1.4);
    p.T_source = cart(1.45);
    p.target = makeRigView(render(p.T_target, 0), p.rig, {});
    p.source_frame = render(p.T_source, 1);
    p.source = makeRigView(p.source_frame, p.rig, {});
    // Start: the constant-velocity prior off by 5 mm along and 2 mm across, 3 mrad of yaw.
    p.init = p.T_source;
    p.init.translation() += Eigen::Vector3d(0.005, 0.002, 0.0);
    p.init.rotate(Eigen::AngleAxisd(0.003, Eigen::Vector3d::UnitZ()));
    return p;
  }();
  return p;
}

/// Two frames of the road rig over 4 m of ISO class B road, as the road preset records them;
/// the start off by what the wheel odometry leaves (2 mm along, 1 mm across, 1 mrad of yaw).
const Pair& roadPair() {
  static const Pair p = [] {
    RoadWorldOptions o;
    o.seed = 61;
    o.length_m = 4.0;
    o.iso_class = "B";
    const World world = buildRoadWorld(o);
    const RayCaster caster(world.mesh);
    const KinectV2Model sensor{KinectV2Options{}};
    Pair p;
    p.rig.cameras = roadRigCameras(RoadRigOptions{}, KinectV2Options{}.intrinsics);
    auto render = [&](const Eigen::Isometry3d& T, int k) { return renderRig(world, caster, sensor, p.rig, T, k); };
    p.T_target.translation() = Eigen::Vector3d(1.5, 0, 0);
    p.T_source.translation() = Eigen::Vector3d(1.58, 0, 0);
    p.target = makeRigView(render(p.T_target, 0), p.rig, {});
    p.source_frame = render(p.T_source, 1);
    p.source = makeRigView(p.source_frame, p.rig, {});
    p.init = p.T_source;
    p.init.translation() += Eigen::Vector3d(0.002, 0.001, 0.0);
    p.init.rotate(Eigen::AngleAxisd(0.001, Eigen::Vector3d::UnitZ()));
    return p;
  }();
  return p;
}

void report(benchmark::State& state, const RegistrationResult& r, const Pair& p = pair()) {
  const Eigen::Isometry3d E = p.T_source.inverse() * r.T_map_cart;
  state.counters["ok"] = r.ok;
  state.counters["err_mm"] = E.translation().norm() * 1e3;
  state.counters["err_mrad"] = Eigen::AngleAxisd(E.rotation()).angle() * 1e3;
  state.counters["along_mm"] = E.translation().x() * 1e3;
}

void BM_Ours(benchmark::State& state) {
  const Pair& p = pair();
  tbb::global_control threads(tbb::global_control::max_allowed_parallelism, state.range(0));
  RegistrationResult r;
  for (auto _ : state) {
    const RigView source = makeRigView(p.source_frame, p.rig, {});
    r = registerToFrame(source, p.target, p.T_target, p.init, IcpOptions{});
    benchmark::DoNotOptimize(r);
  }
  state.counters["iterations"] = r.iterations;
  report(state, r);
}

/// The preparation alone (both cameras' organised clouds and normals), part of every method.
void BM_Prepare(benchmark::State& state) {
  const Pair& p = pair();
  tbb::global_control threads(tbb::global_control::max_allowed_parallelism, state.range(0));
  for (auto _ : state) {
    const RigView source = makeRigView(p.source_frame, p.rig, {});
    benchmark::DoNotOptimize(source);
  }
}

void BM_Peer(benchmark::State& state, RegistrationMethod method) {
  const Pair& p = pair();
  tbb::global_control threads(tbb::global_control::max_allowed_parallelism, state.range(0));
  RegistrationResult r;
  PeerDiagnostics d;
  for (auto _ : state) {
    const RigView source = makeRigView(p.source_frame, p.rig, {});
    r = registerPeer(method, source, p.target, p.T_target, p.init, PeerOptions{}, IcpOptions{}, &d);
    benchmark::DoNotOptimize(r);
  }
  state.counters["points"] = d.source_points;
  if (method == RegistrationMethod::kThesis) state.counters["sift_inliers"] = d.feature_inliers;
  report(state, r);
}

void BM_Open3d(benchmark::State& state, Open3dMethod method) {
  const Pair& p = pair();
  const int threads = static_cast<int>(state.range(0));
  tbb::global_control tbb_threads(tbb::global_control::max_allowed_parallelism, threads);
  RegistrationResult r;
  int points = 0;
  for (auto _ : state) {
    const RigView source = makeRigView(p.source_frame, p.rig, {});
    r = registerOpen3d(method, source, p.target, p.T_target, p.init, threads, IcpOptions{}, &points);
    benchmark::DoNotOptimize(r);
  }
  state.counters["points"] = points;
  report(state, r);
}

/// The road pair: ours as the pipeline runs it (the color term once the geometry proves
/// ill-conditioned), or with the geometry alone (weight 0), and the peers.
void BM_Road(benchmark::State& state, RegistrationMethod method, double photometric_weight_m) {
  const Pair& p = roadPair();
  tbb::global_control threads(tbb::global_control::max_allowed_parallelism, state.range(0));
  IcpOptions icp = PipelineOptions{}.odometry;
  icp.photometric.weight_m = photometric_weight_m;
  RegistrationResult r;
  for (auto _ : state) {
    const RigView source = makeRigView(p.source_frame, p.rig, {});
    r = method == RegistrationMethod::kOurs ? registerToFrame(source, p.target, p.T_target, p.init, icp)
                                            : registerPeer(method, source, p.target, p.T_target, p.init,
                                                           PeerOptions{}, IcpOptions{});
    benchmark::DoNotOptimize(r);
  }
  state.counters["degenerate"] = r.degenerate;
  report(state, r, p);
}

BENCHMARK(BM_Prepare)->Arg(1)->Arg(2)->ArgName("threads")->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_Ours)->Arg(1)->Arg(2)->ArgName("threads")->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK_CAPTURE(BM_Peer, pcl_icp, RegistrationMethod::kPclIcp)->Arg(1)->ArgName("threads")->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK_CAPTURE(BM_Peer, pcl_gicp, RegistrationMethod::kPclGicp)->Arg(1)->ArgName("threads")->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK_CAPTURE(BM_Peer, pcl_ndt, RegistrationMethod::kPclNdt)->Arg(1)->ArgName("threads")->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK_CAPTURE(BM_Open3d, point_to_plane, Open3dMethod::kPointToPlane)->Arg(1)->Arg(2)->ArgName("threads")->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK_CAPTURE(BM_Open3d, gicp, Open3dMethod::kGeneralized)->Arg(1)->Arg(2)->ArgName("threads")->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK_CAPTURE(BM_Peer, thesis, RegistrationMethod::kThesis)->Arg(1)->ArgName("threads")->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK_CAPTURE(BM_Road, ours, RegistrationMethod::kOurs, PipelineOptions{}.odometry.photometric.weight_m)->Arg(1)->Arg(2)->ArgName("threads")->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK_CAPTURE(BM_Road, ours_geometry, RegistrationMethod::kOurs, 0.0)->Arg(1)->ArgName("threads")->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK_CAPTURE(BM_Road, pcl_icp, RegistrationMethod::kPclIcp, 0.0)->Arg(1)->ArgName("threads")->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK_CAPTURE(BM_Road, thesis, RegistrationMethod::kThesis, 0.0)->Arg(1)->ArgName("threads")->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace
}  // namespace scanbench

BENCHMARK_MAIN();
