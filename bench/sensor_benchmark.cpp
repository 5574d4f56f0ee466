// Kinect v2 frames on the rail world (the demo's 10 m, a camera of the rail rig): the ToF depth
// model (phasors at three frequencies, sub-rays at edges, unwrapping, edge filter) still and
// moving at 0.1 m/s (each frequency captured 10 ms apart), against the plain model (one ray a
// pixel plus Gaussian noise) and the primary cast alone; and the 1920 x 1080 color camera
// moving at 0.1 m/s (15 ms exposure, motion blur). At 1 and 2 threads; reports frames/s and
// Mrays/s (all rays cast). For scale, the primary cast over the same track without its ballast
// stones and over a plane, and the edge pixels' sub-rays alone.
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
  // Built in place: the caster keeps pointers into the world's mesh.
  static Scene s;
  static const bool built = [] {
    RailWorldOptions o;
    o.seed = 7;
    o.length_m = 10.0;
    s.world = buildRailWorld(o);
    s.caster = std::make_unique<RayCaster>(s.world.mesh);
    const auto cameras = railRigCameras(s.world.rail, RailRigOptions{}, KinectV2Options{}.intrinsics);
    Eigen::Isometry3d T_cart = Eigen::Isometry3d::Identity();
    T_cart.translation() = Eigen::Vector3d(5.0, 0, s.world.rail.rail_top_z_m);
    s.T_world_cam = T_cart * cameras[0].T_cart_cam;
    return true;
  }();
  (void)built;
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

/// The same camera's primary cast over `mesh` (the scale of what the track costs).
void castOver(benchmark::State& state, const TriangleMesh& mesh) {
  tbb::global_control threads(tbb::global_control::max_allowed_parallelism, state.range(0));
  const KinectV2Options o;
  const RayCaster caster(mesh);
  const Eigen::Isometry3d& T = scene().T_world_cam;
  std::vector<Eigen::Vector3f> dirs;
  for (int v = 0; v < o.intrinsics.height; ++v)
    for (int u = 0; u < o.intrinsics.width; ++u)
      dirs.push_back((T.linear() * o.intrinsics.unproject(u, v, 1.0).normalized()).cast<float>());
  std::vector<RayHit> hits;
  for (auto _ : state) {
    caster.castImage(T.translation().cast<float>(), dirs, o.intrinsics.width, o.intrinsics.height, 6.75f, hits);
    benchmark::DoNotOptimize(hits.data());
  }
  state.counters["Mrays_per_s"] = benchmark::Counter(double(state.iterations()) * double(dirs.size()) * 1e-6,
                                                     benchmark::Counter::kIsRate);
}

/// The track without its ballast stones (95 % of its triangles).
void BM_CastDepthImageWithoutStones(benchmark::State& state) {
  static const TriangleMesh bare = [] {
    const World& w = scene().world;
    TriangleMesh m;
    m.vertices = w.mesh.vertices;
    for (std::size_t t = 0; t < w.mesh.triangles.size(); ++t)
      if (w.materials[w.mesh.materials[t]].name.rfind("ballast_stone", 0) != 0) {
        m.triangles.push_back(w.mesh.triangles[t]);
        m.materials.push_back(w.mesh.materials[t]);
        m.objects.push_back(w.mesh.objects[t]);
      }
    return m;
  }();
  castOver(state, bare);
}
/// One plane at the track's height.
void BM_CastDepthImagePlane(benchmark::State& state) {
  static const TriangleMesh plane = [] {
    TriangleMesh m;
    for (const auto& [x, y] : {std::pair{-5.0, -5.0}, {15.0, -5.0}, {15.0, 5.0}, {-5.0, 5.0}})
      m.addVertex(Eigen::Vector3d(x, y, 0.0));
    m.addTriangle(0, 1, 2, 0);
    m.addTriangle(0, 2, 3, 0);
    return m;
  }();
  castOver(state, plane);
}
BENCHMARK(BM_CastDepthImageWithoutStones)->Arg(1)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_CastDepthImagePlane)->Arg(1)->Unit(benchmark::kMillisecond)->UseRealTime();

/// The ToF model's sub-rays, 4 per depth-edge pixel of the frame (a 4-neighbour more than 1 cm
/// or 2 % away), cast as the model casts them: 16-ray packets of 4 pixels in 2 x 2 blocks.
void BM_CastEdgeSubRays(benchmark::State& state) {
  tbb::global_control threads(tbb::global_control::max_allowed_parallelism, state.range(0));
  const KinectV2Options o;
  const Scene& s = scene();
  const auto& K = o.intrinsics;
  const int W = K.width, H = K.height;
  const Eigen::Vector3f origin = s.T_world_cam.translation().cast<float>();
  std::vector<Eigen::Vector3f> dirs;
  for (int v = 0; v < H; ++v)
    for (int u = 0; u < W; ++u)
      dirs.push_back((s.T_world_cam.linear() * K.unproject(u, v, 1.0).normalized()).cast<float>());
  std::vector<RayHit> hits;
  s.caster->castImage(origin, dirs, W, H, 6.75f, hits);
  std::vector<Eigen::Vector3f> sub;
  for (int by = 0; by < H; by += 2)
    for (int bx = 0; bx < W; bx += 2)
      for (int v = by; v < std::min(H, by + 2); ++v)
        for (int u = bx; u < std::min(W, bx + 2); ++u) {
          const float r = hits[v * W + u].range;
          bool edge = false;
          for (const auto& [du, dv] : {std::pair{1, 0}, {-1, 0}, {0, 1}, {0, -1}}) {
            const int uu = u + du, vv = v + dv;
            if (uu < 0 || vv < 0 || uu >= W || vv >= H) continue;
            const float q = hits[vv * W + uu].range;
            edge |= (r > 0) != (q > 0) || std::abs(r - q) > std::max(0.01f, 0.02f * r);
          }
          if (!edge) continue;
          for (int k = 0; k < 4; ++k)
            sub.push_back((s.T_world_cam.linear() *
                           K.unproject(u + ((k & 1) ? 0.25 : -0.25), v + ((k & 2) ? 0.25 : -0.25), 1.0).normalized())
                              .cast<float>());
        }
  for (auto _ : state) {
    s.caster->castRays(origin, sub, 6.75f, hits, true);
    benchmark::DoNotOptimize(hits.data());
  }
  state.counters["rays_per_frame"] = double(sub.size());
  state.counters["ns_per_ray"] = benchmark::Counter(double(state.iterations()) * double(sub.size()) * 1e-9,
                                                    benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
}
BENCHMARK(BM_CastEdgeSubRays)->Arg(1)->Unit(benchmark::kMillisecond)->UseRealTime();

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
