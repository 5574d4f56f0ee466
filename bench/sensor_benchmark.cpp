// Kinect v2 depth frames on the rail world (the demo's 10 m, a camera of the rail rig): the ToF
// model (phasors at three frequencies, sub-rays at edges, unwrapping, edge filter) against the
// plain model (one ray a pixel plus Gaussian noise), at 1 and 2 threads. Reports frames/s and
// rays/s (primary and sub-rays).
//   build/bench/sensor_benchmark [--benchmark_repetitions=3]
#include <benchmark/benchmark.h>
#include <tbb/global_control.h>

#include "scenes/RailWorld.hpp"
#include "sim/KinectV2Model.hpp"
#include "sim/RailRig.hpp"

namespace scanbench {
namespace {

struct Scene {
  World world;
  std::unique_ptr<RayCaster> caster;
  Eigen::Isometry3d T_world_cam = Eigen::Isometry3d::Identity();
};

const Scene& scene() {
  static const Scene s = [] {
    Scene s;
    RailWorldOptions o;
    o.seed = 7;
    o.length_m = 10.0;
    s.world = buildRailWorld(o);
    s.caster = std::make_unique<RayCaster>(s.world.mesh);
    const auto cameras = railRigCameras(s.world.rail, RailRigOptions{}, KinectV2Options{}.intrinsics);
    Eigen::Isometry3d T_cart = Eigen::Isometry3d::Identity();
    T_cart.translation() = Eigen::Vector3d(5.0, 0, s.world.rail.rail_top_z_m);
    s.T_world_cam = T_cart * cameras[0].T_cart_cam;
    return s;
  }();
  return s;
}

void render(benchmark::State& state, const std::string& model) {
  tbb::global_control threads(tbb::global_control::max_allowed_parallelism, state.range(0));
  KinectV2Options o;
  o.model = model;
  const KinectV2Model sensor(o);
  const Scene& s = scene();
  std::uint64_t key = 0;
  int valid = 0;
  for (auto _ : state) {
    const Frame f = sensor.render(*s.caster, s.world, s.T_world_cam, 0.0, 0, 1, ++key);
    valid = cv::countNonZero(f.depth_m);
    benchmark::DoNotOptimize(valid);
  }
  state.counters["frames_per_s"] = benchmark::Counter(double(state.iterations()), benchmark::Counter::kIsRate);
  state.counters["valid_pixels"] = valid;
}

void BM_RenderTof(benchmark::State& state) { render(state, "tof"); }
void BM_RenderGaussian(benchmark::State& state) { render(state, "gaussian"); }
BENCHMARK(BM_RenderTof)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_RenderGaussian)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace
}  // namespace scanbench

BENCHMARK_MAIN();
