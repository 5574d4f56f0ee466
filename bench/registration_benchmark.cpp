// Pairwise registration on two rendered rail frames 5 cm apart (0.1 m/s at 2 FPS): ours
// (projective point-to-plane, both cameras jointly) against PCL's point-to-plane ICP on the same
// frames, same normals, same start. Reports time and the translation/rotation error. PCL's ICP
// is single-threaded; ours runs at 1 and 2 threads.
//   build/bench/registration_benchmark [--benchmark_repetitions=5]
#include <benchmark/benchmark.h>
#include <pcl/filters/voxel_grid.h>
#include <pcl/point_types.h>
#include <pcl/registration/icp.h>
#include <tbb/global_control.h>

#include "core/Pipeline.hpp"
#include "core/Registration.hpp"
#include "scenes/RailWorld.hpp"
#include "sim/KinectV2Model.hpp"
#include "sim/RailRig.hpp"

namespace scanbench {
namespace {

struct Pair {
  RigView source, target;
  Eigen::Isometry3d T_target = Eigen::Isometry3d::Identity();
  Eigen::Isometry3d T_source = Eigen::Isometry3d::Identity();
  Eigen::Isometry3d init = Eigen::Isometry3d::Identity();
  std::vector<Eigen::Isometry3d> T_cart_cam;
};

const Pair& pair() {
  static const Pair p = [] {
    RailWorldOptions o;
    o.seed = 21;
    o.length_m = 3.0;
    const World world = buildRailWorld(o);
    const RayCaster caster(world.mesh);
    const KinectV2Model sensor{KinectV2Options{}};
    RigCalibration rig;
    rig.cameras = railRigCameras(world.rail, RailRigOptions{}, KinectV2Options{}.intrinsics);
    auto cart = [&](double x) {
      Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
      T.translation() = Eigen::Vector3d(x, 0, world.rail.rail_top_z_m);
      return T;
    };
    auto render = [&](const Eigen::Isometry3d& T, int k) {
      RigFrame f;
      for (std::size_t c = 0; c < rig.cameras.size(); ++c)
        f.frames.push_back(sensor.render(caster, world, T * rig.cameras[c].T_cart_cam, k, int(c), 3, k * 4 + c));
      return makeRigView(f, rig, {});
    };
    Pair p;
    p.T_target = cart(1.4);
    p.T_source = cart(1.45);
    p.target = render(p.T_target, 0);
    p.source = render(p.T_source, 1);
    // Start: the constant-velocity prior off by 5 mm along and 2 mm across, 3 mrad of yaw.
    p.init = p.T_source;
    p.init.translation() += Eigen::Vector3d(0.005, 0.002, 0.0);
    p.init.rotate(Eigen::AngleAxisd(0.003, Eigen::Vector3d::UnitZ()));
    for (const auto& c : rig.cameras) p.T_cart_cam.push_back(c.T_cart_cam);
    return p;
  }();
  return p;
}

void reportError(benchmark::State& state, const Eigen::Isometry3d& estimate) {
  const Eigen::Isometry3d E = pair().T_source.inverse() * estimate;
  state.counters["err_mm"] = E.translation().norm() * 1e3;
  state.counters["err_mrad"] = Eigen::AngleAxisd(E.rotation()).angle() * 1e3;
}

void BM_OursProjectiveRig(benchmark::State& state) {
  const Pair& p = pair();
  tbb::global_control threads(tbb::global_control::max_allowed_parallelism, state.range(0));
  RegistrationResult r;
  for (auto _ : state) {
    r = registerToFrame(p.source, p.target, p.T_target, p.init, IcpOptions{});
    benchmark::DoNotOptimize(r);
  }
  state.counters["ok"] = r.ok;
  state.counters["iterations"] = r.iterations;
  reportError(state, r.T_map_cart);
}

/// Both cameras' points with normals in the cart frame of the given pose, 1 cm voxel grid.
pcl::PointCloud<pcl::PointNormal>::Ptr toPcl(const RigView& v, const Eigen::Isometry3d& T_map_cart) {
  pcl::PointCloud<pcl::PointNormal>::Ptr all(new pcl::PointCloud<pcl::PointNormal>);
  for (std::size_t c = 0; c < v.clouds.size(); ++c) {
    const Eigen::Isometry3d T = T_map_cart * v.T_cart_cam[c];
    const OrganizedCloud& oc = v.clouds[c];
    for (std::size_t i = 0; i < oc.points.size(); ++i) {
      if (!oc.has_normal[i]) continue;
      const Eigen::Vector3f p = (T * oc.points[i].cast<double>()).cast<float>();
      const Eigen::Vector3f n = (T.linear() * oc.normals[i].cast<double>()).cast<float>();
      pcl::PointNormal q;
      q.x = p.x(), q.y = p.y(), q.z = p.z();
      q.normal_x = n.x(), q.normal_y = n.y(), q.normal_z = n.z();
      all->push_back(q);
    }
  }
  pcl::PointCloud<pcl::PointNormal>::Ptr out(new pcl::PointCloud<pcl::PointNormal>);
  pcl::VoxelGrid<pcl::PointNormal> grid;
  grid.setLeafSize(0.01f, 0.01f, 0.01f);
  grid.setInputCloud(all);
  grid.filter(*out);
  return out;
}

void BM_PclPointToPlaneIcp(benchmark::State& state) {
  const Pair& p = pair();
  // Clouds in the target's and the start's frames, prepared outside the timed loop (ours
  // likewise gets its organised clouds and normals ready-made).
  const auto target = toPcl(p.target, p.T_target);
  const auto source = toPcl(p.source, Eigen::Isometry3d::Identity());
  Eigen::Isometry3d estimate = p.init;
  for (auto _ : state) {
    pcl::IterativeClosestPointWithNormals<pcl::PointNormal, pcl::PointNormal> icp;
    icp.setInputSource(source);
    icp.setInputTarget(target);
    icp.setMaxCorrespondenceDistance(0.02);
    icp.setMaximumIterations(50);
    icp.setTransformationEpsilon(1e-12);  // compared with the squared step (NOTES.md)
    icp.setEuclideanFitnessEpsilon(1e-12);
    pcl::PointCloud<pcl::PointNormal> aligned;
    icp.align(aligned, p.init.matrix().cast<float>());
    estimate.matrix() = icp.getFinalTransformation().cast<double>();
    state.counters["converged"] = icp.hasConverged();
    benchmark::DoNotOptimize(aligned);
  }
  state.counters["points"] = static_cast<double>(source->size());
  reportError(state, estimate);
}

BENCHMARK(BM_OursProjectiveRig)->Arg(1)->Arg(2)->ArgName("threads")->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_PclPointToPlaneIcp)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace
}  // namespace scanbench

BENCHMARK_MAIN();
