// Kinect v2 frames on the rail world (the demo's 10 m, a camera of the rail rig): the ToF depth
// model (phasors at three frequencies, sub-rays at edges, unwrapping, edge filter) still and
// moving at 0.1 m/s (each frequency captured 10 ms apart), against the plain model (one ray a
// pixel plus Gaussian noise) and the primary cast alone; and the 1920 x 1080 color camera
// moving at 0.1 m/s (15 ms exposure, motion blur). At 1 and 2 threads; reports frames/s and
// Mrays/s (all rays cast).
//   build/bench/sensor_benchmark [--benchmark_repetitions=3]
#include <benchmark/benchmark.h>
#include <tbb/global_control.h>

#include <functional>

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

/// The camera `dt` seconds later at 0.1 m/s along the track.
Eigen::Isometry3d later(const Eigen::Isometry3d& T, double dt) {
  Eigen::Isometry3d moved = T;
  moved.translation().x() += 0.1 * dt;
  return moved;
}

void counters(benchmark::State& state, std::uint64_t rays_before, int valid) {
  const double rays = double(scene().caster->raysCast() - rays_before);
  state.counters["frames_per_s"] = benchmark::Counter(double(state.iterations()), benchmark::Counter::kIsRate);
  state.counters["Mrays_per_s"] = benchmark::Counter(rays * 1e-6, benchmark::Counter::kIsRate);
  state.counters["rays_per_frame"] = rays / double(state.iterations());
  state.counters["valid_pixels"] = valid;
}

/// The primary cast alone: one ray per depth pixel, as 4 x 4 packets.
void BM_CastDepthImage(benchmark::State& state) {
  tbb::global_control threads(tbb::global_control::max_allowed_parallelism, state.range(0));
  const KinectV2Options o;
  const Scene& s = scene();
  std::vector<Eigen::Vector3f> dirs;
  for (int v = 0; v < o.intrinsics.height; ++v)
    for (int u = 0; u < o.intrinsics.width; ++u)
      dirs.push_back((s.T_world_cam.linear() * o.intrinsics.unproject(u, v, 1.0).normalized()).cast<float>());
  std::vector<RayHit> hits;
  const std::uint64_t rays_before = s.caster->raysCast();
  for (auto _ : state) {
    s.caster->castImage(s.T_world_cam.translation().cast<float>(), dirs, o.intrinsics.width, o.intrinsics.height,
                        6.75f, hits);
    benchmark::DoNotOptimize(hits.data());
  }
  counters(state, rays_before, 0);
}
BENCHMARK(BM_CastDepthImage)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime();

void renderDepth(benchmark::State& state, const std::string& model, bool moving,
                 const std::function<void(KinectV2Options&)>& effect = {},
                 const std::vector<Eigen::Vector3d>& others = {}) {
  tbb::global_control threads(tbb::global_control::max_allowed_parallelism, state.range(0));
  KinectV2Options o;
  o.model = model;
  if (effect) effect(o);
  const KinectV2Model sensor(o);
  const Scene& s = scene();
  const auto offsets = sensor.captureOffsets();
  const std::array<Eigen::Isometry3d, 3> at = {s.T_world_cam, later(s.T_world_cam, moving ? offsets[1] : 0),
                                               later(s.T_world_cam, moving ? offsets[2] : 0)};
  std::uint64_t key = 0;
  int valid = 0;
  const std::uint64_t rays_before = s.caster->raysCast();
  for (auto _ : state) {
    const Frame f = sensor.render(*s.caster, s.world, at, 0.0, 0, 1, ++key, others);
    valid = cv::countNonZero(f.depth_m);
    benchmark::DoNotOptimize(valid);
  }
  counters(state, rays_before, valid);
}

void BM_RenderTofMoving(benchmark::State& state) { renderDepth(state, "tof", true); }
void BM_RenderTofStill(benchmark::State& state) { renderDepth(state, "tof", false); }
void BM_RenderGaussian(benchmark::State& state) { renderDepth(state, "gaussian", false); }
BENCHMARK(BM_RenderTofMoving)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_RenderTofStill)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_RenderGaussian)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime();

// What each optional effect costs, on top of the moving ToF frame (2 threads).
void BM_EffectBilateral(benchmark::State& state) {
  renderDepth(state, "tof", true, [](KinectV2Options& o) { o.bilateral_filter = true; });
}
void BM_EffectMultipath2(benchmark::State& state) {
  renderDepth(state, "tof", true, [](KinectV2Options& o) { o.multipath = true; });
}
void BM_EffectAmbientAndSystematic(benchmark::State& state) {
  renderDepth(state, "tof", true, [](KinectV2Options& o) {
    o.ambient_nir = 1.0;
    o.range_offset_mm = 2;
    o.wiggling_amplitude_mm = 2;
    o.temperature_drift_mm = 3;
  });
}
void BM_EffectInterference(benchmark::State& state) {
  // The rig's other camera, beside this one.
  const Eigen::Vector3d other = scene().T_world_cam.translation() + Eigen::Vector3d(0, 1.0, 0);
  renderDepth(state, "tof", true, [](KinectV2Options& o) { o.interference = true; }, {other});
}
BENCHMARK(BM_EffectInterference)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_EffectBilateral)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_EffectMultipath2)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_EffectAmbientAndSystematic)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime();

void BM_RenderColor(benchmark::State& state) {
  tbb::global_control threads(tbb::global_control::max_allowed_parallelism, state.range(0));
  const KinectV2Model sensor{KinectV2Options{}};
  const Scene& s = scene();
  const auto exposure = sensor.colorExposure();
  std::uint64_t key = 0;
  const std::uint64_t rays_before = s.caster->raysCast();
  int lit = 0;
  for (auto _ : state) {
    const cv::Mat bgr = sensor.renderColor(*s.caster, s.world, later(s.T_world_cam, exposure[0]),
                                           later(s.T_world_cam, exposure[1]), 1, ++key);
    lit = bgr.at<cv::Vec3b>(540, 960)[1];
    benchmark::DoNotOptimize(lit);
  }
  counters(state, rays_before, lit);
}
BENCHMARK(BM_RenderColor)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace
}  // namespace scanbench

BENCHMARK_MAIN();
