// Pairwise registration on rendered rail frame pairs 5 cm apart (0.1 m/s at 2 FPS), six of them
// at different places along 3 m of track, and on road frame pairs 8 cm apart (the road rig at
// 0.4 m/s, 5 FPS, where only ours' color term fixes the motion along the road: BM_Road*), four
// of them; every method on the same frames from the same starts: ours (projective
// point-to-plane, both cameras jointly), PCL's point-to-plane ICP, GICP and NDT, Open3D's
// point-to-plane ICP and GICP, and the thesis pipeline (SIFT + RANSAC -> PCL ICP -> PCL NDT).
// Each iteration registers every pair, paying what the pipeline pays per frame pair: the
// source frame's preparation (organised cloud, normals) and the method's own work (PCL: voxel
// grid of both clouds, search structures) to the pose. Counters: ms_per_pair, and against the
// true poses the RMS over the pairs of the translation and rotation errors (err_mm, err_mrad),
// the worst (max_mm, max_mrad), the mean along-track error (along_mm) and the pairs judged ok.
// One pair's error is one noise draw; the RMS over several is what a comparison can rest on.
//   build/bench/registration_benchmark [--benchmark_repetitions=3]
#include <benchmark/benchmark.h>
#include <tbb/global_control.h>

#include <algorithm>
#include <cmath>
#include <vector>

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
  RigView target_plane_points;  ///< the target with NormalOptions::plane_points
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

NormalOptions planePoints() {
  NormalOptions o;
  o.plane_points = true;
  return o;
}

/// Pairs over `world`: for each x the cart at x (height z) is the target, `step` on the source
/// (frame keys 2i, 2i + 1), and the start is the source off by `along`, `across` and `yaw`.
std::vector<Pair> pairsOver(const World& world, const RigCalibration& rig, const std::vector<double>& xs, double z,
                            double step, double along, double across, double yaw) {
  const RayCaster caster(world.mesh);
  const KinectV2Model sensor{KinectV2Options{}};
  auto cart = [&](double x) {
    Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
    T.translation() = Eigen::Vector3d(x, 0, z);
    return T;
  };
  std::vector<Pair> out;
  for (const double x : xs) {
    const int k = 2 * int(out.size());
    Pair p;
    p.rig = rig;
    p.T_target = cart(x);
    p.T_source = cart(x + step);
    const RigFrame target = renderRig(world, caster, sensor, p.rig, p.T_target, k);
    p.target = makeRigView(target, p.rig, {});
    p.target_plane_points = makeRigView(target, p.rig, planePoints());
    p.source_frame = renderRig(world, caster, sensor, p.rig, p.T_source, k + 1);
    p.source = makeRigView(p.source_frame, p.rig, {});
    p.init = p.T_source;
    p.init.translation() += Eigen::Vector3d(along, across, 0.0);
    p.init.rotate(Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()));
    out.push_back(std::move(p));
  }
  return out;
}

/// Rail pairs: the target at x, the source 5 cm on, for six x along 3 m of track; the start is
/// the constant-velocity prior off by 5 mm along and 2 mm across, 3 mrad of yaw.
const std::vector<Pair>& pairs() {
  static const std::vector<Pair> all = [] {
    RailWorldOptions o;
    o.seed = 21;
    o.length_m = 3.0;
    const World world = buildRailWorld(o);
    RigCalibration rig;
    rig.cameras = railRigCameras(world.rail, RailRigOptions{}, KinectV2Options{}.intrinsics);
    return pairsOver(world, rig, {0.9, 1.15, 1.4, 1.65, 1.9, 2.15}, world.rail.rail_top_z_m, 0.05, 0.005, 0.002, 0.003);
  }();
  return all;
}

/// Road pairs over 4 m of ISO class B road, as the road preset records them (8 cm apart), at
/// four places; the start off by what the wheel odometry leaves (2 mm along, 1 mm across,
/// 1 mrad of yaw).
const std::vector<Pair>& roadPairs() {
  static const std::vector<Pair> all = [] {
    RoadWorldOptions o;
    o.seed = 61;
    o.length_m = 4.0;
    o.iso_class = "B";
    const World world = buildRoadWorld(o);
    RigCalibration rig;
    rig.cameras = roadRigCameras(RoadRigOptions{}, KinectV2Options{}.intrinsics);
    return pairsOver(world, rig, {1.1, 1.5, 1.9, 2.3}, 0.0, 0.08, 0.002, 0.001, 0.001);
  }();
  return all;
}

/// Milliseconds per pair of an iteration that handles `pairs` of them.
benchmark::Counter msPerPair(std::size_t pairs) {
  return benchmark::Counter(double(pairs) * 1e-3, benchmark::Counter::kIsIterationInvariantRate |
                                                      benchmark::Counter::kInvert);
}

/// Registers every pair with `method(pair)` in each iteration; the counters over the pairs.
template <typename Method>
void runPairs(benchmark::State& state, const std::vector<Pair>& ps, Method&& method) {
  std::vector<RegistrationResult> results(ps.size());
  for (auto _ : state)
    for (std::size_t i = 0; i < ps.size(); ++i) {
      results[i] = method(ps[i]);
      benchmark::DoNotOptimize(results[i]);
    }
  double sum_mm2 = 0, sum_mrad2 = 0, max_mm = 0, max_mrad = 0, along = 0;
  int ok = 0;
  for (std::size_t i = 0; i < ps.size(); ++i) {
    const Eigen::Isometry3d E = ps[i].T_source.inverse() * results[i].T_map_cart;
    const double mm = E.translation().norm() * 1e3, mrad = Eigen::AngleAxisd(E.rotation()).angle() * 1e3;
    sum_mm2 += mm * mm, sum_mrad2 += mrad * mrad;
    max_mm = std::max(max_mm, mm), max_mrad = std::max(max_mrad, mrad);
    along += E.translation().x() * 1e3;
    ok += results[i].ok;
  }
  const double n = double(ps.size());
  state.counters["pairs"] = n;
  state.counters["ms_per_pair"] = msPerPair(ps.size());
  state.counters["err_mm"] = std::sqrt(sum_mm2 / n);
  state.counters["err_mrad"] = std::sqrt(sum_mrad2 / n);
  state.counters["max_mm"] = max_mm;
  state.counters["max_mrad"] = max_mrad;
  state.counters["along_mm"] = along / n;
  state.counters["ok"] = ok;
}

/// Ours from each pair's source frame, prepared in the loop: its points as measured, or
/// (`plane_points`) each where its ray meets its window's plane, in both frames.
void BM_Ours(benchmark::State& state, bool plane_points) {
  tbb::global_control threads(tbb::global_control::max_allowed_parallelism, state.range(0));
  int iterations = 0;
  const NormalOptions normals = plane_points ? planePoints() : NormalOptions{};
  runPairs(state, pairs(), [&](const Pair& p) {
    const RigView source = makeRigView(p.source_frame, p.rig, normals);
    const RegistrationResult r = registerToFrame(source, plane_points ? p.target_plane_points : p.target, p.T_target,
                                                 p.init, IcpOptions{});
    iterations = r.iterations;
    return r;
  });
  state.counters["iterations"] = iterations;  // the last pair's
}

/// Ours with the color term on every pair (registration.photometric_always; the rail pairs'
/// geometry would not ask for it), the source's texture made in the loop with its clouds.
void BM_OursColor(benchmark::State& state) {
  tbb::global_control threads(tbb::global_control::max_allowed_parallelism, state.range(0));
  IcpOptions icp = PipelineOptions{}.odometry;
  icp.photometric.only_when_degenerate = false;
  int photometric = 0;
  runPairs(state, pairs(), [&](const Pair& p) {
    const RigView source = makeRigView(p.source_frame, p.rig, {});
    const RegistrationResult r = registerToFrame(source, p.target, p.T_target, p.init, icp);
    photometric = r.photometric_correspondences;
    return r;
  });
  state.counters["photometric"] = photometric;  // the last pair's color residuals
}

/// The preparation alone (both cameras' organised clouds and normals), part of every method.
void BM_Prepare(benchmark::State& state, bool plane_points) {
  tbb::global_control threads(tbb::global_control::max_allowed_parallelism, state.range(0));
  const std::vector<Pair>& ps = pairs();
  const NormalOptions normals = plane_points ? planePoints() : NormalOptions{};
  for (auto _ : state)
    for (const Pair& p : ps) {
      const RigView source = makeRigView(p.source_frame, p.rig, normals);
      benchmark::DoNotOptimize(source);
    }
  state.counters["ms_per_pair"] = msPerPair(ps.size());
}

void BM_Peer(benchmark::State& state, RegistrationMethod method) {
  tbb::global_control threads(tbb::global_control::max_allowed_parallelism, state.range(0));
  PeerDiagnostics d;
  runPairs(state, pairs(), [&](const Pair& p) {
    const RigView source = makeRigView(p.source_frame, p.rig, {});
    return registerPeer(method, source, p.target, p.T_target, p.init, PeerOptions{}, IcpOptions{}, &d);
  });
  state.counters["points"] = d.source_points;  // the last pair's
  if (method == RegistrationMethod::kThesis) state.counters["sift_inliers"] = d.feature_inliers;
}

void BM_Open3d(benchmark::State& state, Open3dMethod method) {
  const int threads = static_cast<int>(state.range(0));
  tbb::global_control tbb_threads(tbb::global_control::max_allowed_parallelism, threads);
  int points = 0;
  runPairs(state, pairs(), [&](const Pair& p) {
    const RigView source = makeRigView(p.source_frame, p.rig, {});
    return registerOpen3d(method, source, p.target, p.T_target, p.init, threads, IcpOptions{}, &points);
  });
  state.counters["points"] = points;  // the last pair's
}

/// The road pairs: ours as the pipeline runs it (the color term once the geometry proves
/// ill-conditioned), or with the geometry alone (weight 0), and the peers.
void BM_Road(benchmark::State& state, RegistrationMethod method, double photometric_weight_m, bool plane_points) {
  tbb::global_control threads(tbb::global_control::max_allowed_parallelism, state.range(0));
  IcpOptions icp = PipelineOptions{}.odometry;
  icp.photometric.weight_m = photometric_weight_m;
  const NormalOptions normals = plane_points ? planePoints() : NormalOptions{};
  int degenerate = 0;
  runPairs(state, roadPairs(), [&](const Pair& p) {
    const RigView source = makeRigView(p.source_frame, p.rig, normals);
    const RegistrationResult r = method == RegistrationMethod::kOurs
                                     ? registerToFrame(source, plane_points ? p.target_plane_points : p.target,
                                                       p.T_target, p.init, icp)
                                     : registerPeer(method, source, p.target, p.T_target, p.init, PeerOptions{}, IcpOptions{});
    degenerate += r.degenerate;
    return r;
  });
  state.counters["degenerate"] = degenerate / std::max<double>(1, double(state.iterations()));  // pairs a pass
}

BENCHMARK_CAPTURE(BM_Prepare, points, false)->Arg(1)->Arg(2)->ArgName("threads")->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK_CAPTURE(BM_Prepare, plane_points, true)->Arg(1)->Arg(2)->ArgName("threads")->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK_CAPTURE(BM_Ours, points, false)->Arg(1)->Arg(2)->ArgName("threads")->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK_CAPTURE(BM_Ours, plane_points, true)->Arg(1)->Arg(2)->ArgName("threads")->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_OursColor)->Arg(1)->Arg(2)->ArgName("threads")->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK_CAPTURE(BM_Peer, pcl_icp, RegistrationMethod::kPclIcp)->Arg(1)->ArgName("threads")->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK_CAPTURE(BM_Peer, pcl_gicp, RegistrationMethod::kPclGicp)->Arg(1)->ArgName("threads")->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK_CAPTURE(BM_Peer, pcl_ndt, RegistrationMethod::kPclNdt)->Arg(1)->ArgName("threads")->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK_CAPTURE(BM_Open3d, point_to_plane, Open3dMethod::kPointToPlane)->Arg(1)->Arg(2)->ArgName("threads")->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK_CAPTURE(BM_Open3d, gicp, Open3dMethod::kGeneralized)->Arg(1)->Arg(2)->ArgName("threads")->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK_CAPTURE(BM_Peer, thesis, RegistrationMethod::kThesis)->Arg(1)->ArgName("threads")->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK_CAPTURE(BM_Road, ours, RegistrationMethod::kOurs, PipelineOptions{}.odometry.photometric.weight_m, false)->Arg(1)->Arg(2)->ArgName("threads")->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK_CAPTURE(BM_Road, ours_plane_points, RegistrationMethod::kOurs, PipelineOptions{}.odometry.photometric.weight_m, true)->Arg(1)->Arg(2)->ArgName("threads")->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK_CAPTURE(BM_Road, ours_geometry, RegistrationMethod::kOurs, 0.0, false)->Arg(1)->ArgName("threads")->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK_CAPTURE(BM_Road, pcl_icp, RegistrationMethod::kPclIcp, 0.0, false)->Arg(1)->ArgName("threads")->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK_CAPTURE(BM_Road, thesis, RegistrationMethod::kThesis, 0.0, false)->Arg(1)->ArgName("threads")->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace
}  // namespace scanbench

BENCHMARK_MAIN();
