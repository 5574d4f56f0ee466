// The sensor model against its specification: noise law on a flat plate, working range,
// determinism across thread counts.
#include <gtest/gtest.h>
#include <tbb/global_control.h>

#include <cmath>
#include <cstring>

#include "TestWorlds.hpp"
#include "core/CpuFeatures.hpp"
#include "scenes/MeshShapes.hpp"

namespace scanbench {
namespace {

/// The 2 m test track, its caster, and the rail rig's first camera 1 m along it.
struct RailCamera {
  World w = buildRailWorld(testing::tinyTrack(2.0));
  RayCaster caster{w.mesh};
  Eigen::Isometry3d T = testing::cartAt(w, 1.0) * testing::railRig(w).cameras[0].T_cart_cam;
};

/// A 4 x 4 m plate facing the camera at distance z, tilted by theta about the camera's x axis.
World plateWorld(double z, double theta) {
  World w;
  w.materials = {Material{"plate", {0.5f, 0.5f, 0.5f}, 0.5f, 0.0f}};
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.translate(Eigen::Vector3d(0, 0, z));
  T.rotate(Eigen::AngleAxisd(theta, Eigen::Vector3d::UnitX()));
  addBox(w.mesh, T, {2.0, 2.0, 0.001}, 0);
  return w;
}

struct SigmaCheck {
  double measured;  ///< std of (noisy - clean) depth over the central pixels
  double expected;  ///< RMS of the model's sigma over the same pixels (their z and incidence)
};

SigmaCheck sigmaOnPlate(double z, double theta) {
  const World w = plateWorld(z, theta);
  const RayCaster caster(w.mesh);
  KinectV2Options noisy;
  KinectV2Options clean;
  clean.noise = false;
  const Frame a = KinectV2Model(noisy).render(caster, w, Eigen::Isometry3d::Identity(), 0, 0, 9, 1);
  const Frame b = KinectV2Model(clean).render(caster, w, Eigen::Isometry3d::Identity(), 0, 0, 9, 1);
  const Eigen::Vector3d normal = Eigen::AngleAxisd(theta, Eigen::Vector3d::UnitX()) * Eigen::Vector3d::UnitZ();
  double sum = 0, sq = 0, model_sq = 0;
  int n = 0;
  for (int v = 162; v < 262; ++v)
    for (int u = 206; u < 306; ++u) {
      const double d = a.depth_m.at<float>(v, u) - b.depth_m.at<float>(v, u);
      sum += d;
      sq += d * d;
      const Eigen::Vector3d ray = noisy.intrinsics.unproject(u, v, 1.0).normalized();
      const double incidence = std::acos(std::abs(ray.dot(normal)));
      model_sq += std::pow(kinectAxialSigma(noisy, b.depth_m.at<float>(v, u), incidence), 2);
      ++n;
    }
  const double mean = sum / n;
  return {std::sqrt(sq / n - mean * mean), std::sqrt(model_sq / n)};
}

TEST(KinectV2Model, AxialNoiseFollowsFankhauser2015) {
  const KinectV2Options o;
  // Closed form at 0.6 m, normal incidence: 1.5 - 0.3 + 0.108 = 1.308 mm.
  EXPECT_NEAR(kinectAxialSigma(o, 0.6, 0.0), 1.308e-3, 1e-9);
  for (double z : {0.6, 1.0, 2.0}) {
    for (double theta : {0.0, 0.6}) {
      // 10,000 samples: the relative standard error of a std is ~0.7%.
      const SigmaCheck s = sigmaOnPlate(z, theta);
      EXPECT_NEAR(s.measured / s.expected, 1.0, 0.03) << "z " << z << " theta " << theta;
    }
  }
}

TEST(KinectV2Model, InvalidOutsideWorkingRange) {
  for (double z : {0.4, 4.8}) {
    const World w = plateWorld(z, 0.0);
    const RayCaster caster(w.mesh);
    const Frame f = KinectV2Model(KinectV2Options{}).render(caster, w, Eigen::Isometry3d::Identity(), 0, 0, 1, 1);
    EXPECT_EQ(cv::countNonZero(f.depth_m), 0) << "plate at " << z << " m";
  }
  const World w = plateWorld(2.0, 0.0);
  const RayCaster caster(w.mesh);
  const Frame f = KinectV2Model(KinectV2Options{}).render(caster, w, Eigen::Isometry3d::Identity(), 0, 0, 1, 1);
  EXPECT_EQ(cv::countNonZero(f.depth_m), 512 * 424);
}

TEST(KinectV2Model, SameSeedSameFrameOnAnyThreadCount) {
  const RailCamera scene;
  const auto& [w, caster, T] = scene;
  const KinectV2Model sensor{KinectV2Options{}};
  Eigen::Isometry3d T_close = T;
  T_close.translation() += T.linear().col(0) * 0.01;  // the color exposure sees 1 cm of motion
  // Moving at 0.1 m/s between the three captures: moved rays met with seen triangles.
  std::array<Eigen::Isometry3d, 3> moving = {T, T, T};
  moving[1].translation() += T.linear().col(0) * 0.001;
  moving[2].translation() += T.linear().col(0) * 0.002;
  Frame one, two, moved_one, moved_two;
  cv::Mat color_one, color_two;
  {
    tbb::global_control c(tbb::global_control::max_allowed_parallelism, 1);
    one = sensor.render(caster, w, T, 0, 0, 42, 3);
    moved_one = sensor.render(caster, w, moving, 0, 0, 42, 3);
    color_one = sensor.renderColor(caster, w, T, T_close, 42, 3);
  }
  {
    tbb::global_control c(tbb::global_control::max_allowed_parallelism, 2);
    two = sensor.render(caster, w, T, 0, 0, 42, 3);
    moved_two = sensor.render(caster, w, moving, 0, 0, 42, 3);
    color_two = sensor.renderColor(caster, w, T, T_close, 42, 3);
  }
  EXPECT_EQ(cv::norm(one.depth_m, two.depth_m, cv::NORM_INF), 0.0);
  EXPECT_EQ(cv::norm(moved_one.depth_m, moved_two.depth_m, cv::NORM_INF), 0.0);
  EXPECT_GT(cv::norm(one.depth_m, moved_one.depth_m, cv::NORM_INF), 0.0);  // the motion matters
  EXPECT_EQ(cv::norm(color_one, color_two, cv::NORM_INF), 0.0);
  EXPECT_EQ(color_one.cols, 1920);
  EXPECT_EQ(color_one.rows, 1080);
  const Frame other = sensor.render(caster, w, T, 0, 0, 43, 3);
  EXPECT_GT(cv::norm(one.depth_m, other.depth_m, cv::NORM_INF), 0.0);  // the seed matters
  // The rig sees the rail: with one ray per pixel and no ToF, most pixels are valid at ~0.6 m.
  KinectV2Options plain;
  plain.model = "gaussian";
  const Frame g = KinectV2Model(plain).render(caster, w, T, 0, 0, 42, 3);
  EXPECT_GT(cv::countNonZero(g.depth_m), 512 * 424 * 9 / 10);
  // The ToF model drops pixels where returns mix: at depth edges (of stones, ties, the rail).
  int dropped = 0, at_edges = 0;
  for (int v = 1; v + 1 < 424; ++v)
    for (int u = 1; u + 1 < 512; ++u) {
      const float z = g.depth_m.at<float>(v, u);
      if (z <= 0 || one.depth_m.at<float>(v, u) > 0) continue;
      ++dropped;
      bool edge = false;
      for (int dv = -1; dv <= 1; ++dv)
        for (int du = -1; du <= 1; ++du) {
          const float q = g.depth_m.at<float>(v + dv, u + du);
          edge |= q <= 0 || std::abs(q - z) > 0.01f;
        }
      at_edges += edge;
    }
  EXPECT_GT(dropped, 1000);
  EXPECT_GT(at_edges, dropped * 9 / 10) << at_edges << " of " << dropped;
}

/// Counts a frame's valid pixels in the central `size` x `size` (about 0.16 deg a pixel).
int validCentre(const Frame& f, int size = 100) {
  return cv::countNonZero(f.depth_m(cv::Rect(256 - size / 2, 212 - size / 2, size, size)));
}

TEST(KinectV2Model, FlyingPixelsAtAStepEdgeAndTheEdgeFilter) {
  // A near plate at 0.8 m over the left half of the view, the far plate at 1.0 m behind it.
  World w = plateWorld(1.0, 0.0);
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.translate(Eigen::Vector3d(-1.0, 0, 0.8));
  addBox(w.mesh, T, {1.0, 2.0, 0.001}, 0);
  const RayCaster caster(w.mesh);
  auto between = [&](bool edge_filter) {
    KinectV2Options o;
    o.noise = false;
    o.edge_filter = edge_filter;
    const Frame f = KinectV2Model(o).render(caster, w, Eigen::Isometry3d::Identity(), 0, 0, 1, 1);
    int n = 0;
    for (int v = 0; v < 424; ++v)
      for (int u = 0; u < 512; ++u) {
        const float z = f.depth_m.at<float>(v, u);
        n += z > 0.805f && z < 0.995f;
      }
    return n;
  };
  // The pixels on the edge mix both returns and decode in between, one a row; the filter
  // drops them.
  EXPECT_GE(between(false), 300);
  EXPECT_EQ(between(true), 0);
}

TEST(KinectV2Model, WeakReturnsAreInvalidAndSpecularHighlightsSaturate) {
  World w = plateWorld(1.5, 0.0);
  const Eigen::Isometry3d I = Eigen::Isometry3d::Identity();
  const KinectV2Options o;
  {
    const RayCaster caster(w.mesh);
    EXPECT_EQ(validCentre(KinectV2Model(o).render(caster, w, I, 0, 0, 1, 1)), 100 * 100);
    w.materials[0].nir_reflectivity = 0.02f;  // a black target
    EXPECT_EQ(validCentre(KinectV2Model(o).render(caster, w, I, 0, 0, 1, 1)), 0);
  }
  // Grazing: a plate seen at 85 deg (+-1 deg over the central 10 x 10) returns nothing.
  const World grazing = plateWorld(1.0, 85 * M_PI / 180);
  const RayCaster grazing_caster(grazing.mesh);
  EXPECT_EQ(validCentre(KinectV2Model(o).render(grazing_caster, grazing, I, 0, 0, 1, 1), 10), 0);
  // Polished steel facing the camera saturates where the mirror lobe points back at it (the
  // central 20 x 20, within 2 deg); turned 30 deg away, the lobe misses the camera.
  for (double theta : {0.0, 30 * M_PI / 180}) {
    World steel = plateWorld(0.6, theta);
    steel.materials[0].specular = 0.4f;
    steel.materials[0].nir_reflectivity = 0.55f;
    const RayCaster caster(steel.mesh);
    const Frame f = KinectV2Model(o).render(caster, steel, I, 0, 0, 1, 1);
    if (theta == 0.0) EXPECT_EQ(validCentre(f, 20), 0);
    else EXPECT_EQ(validCentre(f), 100 * 100);
  }
}

/// A plate 1 m ahead turned 40 deg about the vertical: moving sideways, each frequency's
/// capture sees it at another range.
World turnedPlateWorld() {
  World turned;
  turned.materials = plateWorld(1.0, 0.0).materials;
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.translate(Eigen::Vector3d(0, 0, 1.0));
  T.rotate(Eigen::AngleAxisd(40 * M_PI / 180, Eigen::Vector3d::UnitY()));
  addBox(turned.mesh, T, {2.0, 2.0, 0.001}, 0);
  return turned;
}

/// The mean |difference| of two frames' depths over the 100 x 100 pixels about the centre
/// where both have one; `n` how many do.
double centreDepthDifference(const Frame& a, const Frame& b, int* n) {
  double sum = 0;
  *n = 0;
  for (int v = 162; v < 262; ++v)
    for (int u = 206; u < 306; ++u) {
      const float za = a.depth_m.at<float>(v, u), zb = b.depth_m.at<float>(v, u);
      if (za > 0 && zb > 0) sum += std::abs(za - zb), ++*n;
    }
  return *n ? sum / *n : 0.0;
}

// The decoded depth of a moving camera is the depth seen from where it was at the captures'
// f^2-weighted mean time, 13.8 ms after the first: the instant `sensor.depth_stamp: depth`
// stamps. Against the first capture's pose the plate is centimetres off at 2 m/s; against
// that instant's, a hundredth of a micrometre.
TEST(KinectV2Model, MovingDepthShowsTheCapturesWeightedMeanInstant) {
  const World turned = turnedPlateWorld();
  const RayCaster caster(turned.mesh);
  KinectV2Options o;
  o.noise = false;
  const KinectV2Model sensor(o);
  const double delta = sensor.depthTimeAfterFirstCapture();
  EXPECT_NEAR(delta, 0.0138, 0.0001);  // (16^2 x 10 + 120^2 x 20) / (80^2 + 16^2 + 120^2) ms
  EXPECT_EQ(sensor.stampAfterFirstCapture(), 0.0);  // stamped at the first capture by default
  KinectV2Options stamped = o;
  stamped.depth_stamp = "depth";
  EXPECT_EQ(KinectV2Model::stampAfterFirstCapture(stamped), delta);
  KinectV2Options gaussian = stamped;
  gaussian.model = "gaussian";
  EXPECT_EQ(KinectV2Model::stampAfterFirstCapture(gaussian), 0.0);  // its depth is the first capture's
  const double speed = 2.0;
  const Frame moving =
      sensor.render(caster, turned, sensor.capturePoses(Eigen::Isometry3d::Identity(), {speed, 0, 0}), 0, 0, 1, 1);
  const auto meanError = [&](double t) {
    Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
    pose.translation().x() = speed * t;
    int n = 0;
    const double error = centreDepthDifference(moving, sensor.render(caster, turned, pose, 0, 0, 1, 1), &n);
    EXPECT_GT(n, 9000);
    return error;
  };
  EXPECT_GT(meanError(0.0), 0.015);      // 23 mm: 28 mm of motion, the plate at 40 deg
  EXPECT_LT(meanError(delta), 1e-6);     // 0.03 um: float rounding
}

TEST(KinectV2Model, DepthErrorGrowsWithSpeedDuringCapture) {
  // A plate turned 40 deg about the vertical: moving sideways, each frequency's capture sees it
  // at another range, and the decoded depth is off by what the motion explains.
  const World turned = turnedPlateWorld();
  const RayCaster caster(turned.mesh);
  KinectV2Options o;
  o.noise = false;
  const KinectV2Model sensor(o);
  const Frame still = sensor.render(caster, turned, Eigen::Isometry3d::Identity(), 0, 0, 1, 1);
  std::vector<double> errors;
  for (double speed : {0.0, 0.1, 0.5, 2.0}) {
    const Frame moving =
        sensor.render(caster, turned, sensor.capturePoses(Eigen::Isometry3d::Identity(), {speed, 0, 0}), 0, 0, 1, 1);
    int n = 0;
    errors.push_back(centreDepthDifference(moving, still, &n));
    ASSERT_GT(n, 9000) << speed;
  }
  EXPECT_EQ(errors[0], 0.0);  // unmoved: the same frame
  EXPECT_GT(errors[1], 0.0);
  EXPECT_GT(errors[2], errors[1]);
  EXPECT_GT(errors[3], errors[2]);
  // Small motions: the error is linear in speed (phases off by what the range changed).
  EXPECT_NEAR(errors[2] / errors[1], 5.0, 1.0);
  // 2 m/s moves the camera 40 mm over the captures, the plate's range by ~tan(40 deg) of that:
  // millimetres to centimetres of error, the thesis's reason to stay at 0.1 m/s.
  EXPECT_GT(errors[3], 0.003);
}

/// Mean and std of depth over the central 100 x 100 pixels (valid only), and the valid count.
struct PatchStats {
  double mean = 0, std = 0;
  int valid = 0;
};
PatchStats centrePatch(const cv::Mat& depth, const cv::Mat* reference = nullptr) {
  double sum = 0, sq = 0;
  int n = 0;
  for (int v = 162; v < 262; ++v)
    for (int u = 206; u < 306; ++u) {
      const float z = depth.at<float>(v, u);
      if (z <= 0) continue;
      const double d = reference ? z - reference->at<float>(v, u) : z;
      sum += d, sq += d * d, ++n;
    }
  PatchStats s;
  s.valid = n;
  if (n == 0) return s;
  s.mean = sum / n;
  s.std = std::sqrt(std::max(0.0, sq / n - s.mean * s.mean));
  return s;
}

TEST(KinectV2Model, OptionalEffectsDoWhatTheySay) {
  const World w = plateWorld(1.0, 0.0);
  const RayCaster caster(w.mesh);
  const Eigen::Isometry3d I = Eigen::Isometry3d::Identity();
  const auto depth = [&](const KinectV2Options& o, double t = 0) {
    return KinectV2Model(o).render(caster, w, I, t, 0, 5, 5).depth_m;
  };
  KinectV2Options clean;
  clean.noise = false;
  const cv::Mat truth = depth(clean);
  const PatchStats base = centrePatch(depth(KinectV2Options{}), &truth);
  // The bilateral filter averages neighbours on one surface: noise falls (by about 2-3x).
  KinectV2Options bilateral;
  bilateral.bilateral_filter = true;
  EXPECT_LT(centrePatch(depth(bilateral), &truth).std, 0.6 * base.std);
  // Ambient light: shot noise grows by sqrt(1 + ambient / return). The plate's return at 1 m
  // is 0.5 x 1 / 1^2 = 0.5; ambient 1.5 x reflectivity 0.5 = 0.75: x sqrt(2.5).
  KinectV2Options sunny;
  sunny.ambient_nir = 1.5;
  EXPECT_NEAR(centrePatch(depth(sunny), &truth).std / base.std, std::sqrt(2.5), 0.08);
  sunny.ambient_nir = 50;  // direct sun on a white plate: the pixels saturate
  EXPECT_EQ(centrePatch(depth(sunny)).valid, 0);
  // Systematic errors on the clean range (the patch's rays are within 8 deg of the axis, so
  // a range error e shows as about e in depth).
  KinectV2Options offset = clean;
  offset.range_offset_mm = 5;
  EXPECT_NEAR(centrePatch(depth(offset), &truth).mean, 0.005, 0.0001);
  KinectV2Options warm = clean;
  warm.temperature_drift_mm = 4;
  warm.warmup_tau_s = 100;
  EXPECT_NEAR(centrePatch(depth(warm, 0.0), &truth).mean, 0.004, 0.0001);
  EXPECT_NEAR(centrePatch(depth(warm, 300.0), &truth).mean, 0.004 * std::exp(-3.0), 0.0001);
  KinectV2Options wiggle = clean;
  wiggle.wiggling_amplitude_mm = 3;
  const PatchStats wiggled = centrePatch(depth(wiggle), &truth);
  EXPECT_NEAR(wiggled.mean, 0.003 * std::sin(2 * M_PI * 1.0 / wiggle.wiggling_period_m), 0.0003);
  // Interference: a second unit 30 cm beside this one lights the plate as brightly as this
  // one does: its light's shot noise (x sqrt(1 + ~1)) and an unlocked phasor (a bias).
  KinectV2Options interfering;
  interfering.interference = true;
  const std::vector<Eigen::Vector3d> other = {Eigen::Vector3d(0.3, 0, 0)};
  const PatchStats disturbed = centrePatch(
      KinectV2Model(interfering).render(caster, w, {I, I, I}, 0, 0, 5, 5, other).depth_m, &truth);
  EXPECT_GT(disturbed.std, 1.25 * base.std);
  EXPECT_LT(disturbed.std, 1.6 * base.std);
  KinectV2Options alone = interfering;
  alone.interference = false;  // switched off, the other unit changes nothing
  EXPECT_EQ(cv::norm(KinectV2Model(alone).render(caster, w, {I, I, I}, 0, 0, 5, 5, other).depth_m,
                     depth(KinectV2Options{}), cv::NORM_INF), 0.0);
  // Multipath: a flat plate lights nothing else; it changes nothing there.
  KinectV2Options multipath = clean;
  multipath.multipath = true;
  EXPECT_EQ(cv::norm(depth(multipath), truth, cv::NORM_INF), 0.0);
}

TEST(KinectV2Model, MultipathPushesDepthAwayWhereAnotherSurfaceLightsIt) {
  // A white wall at z = 1 m and a white floor 15 cm below the optical axis meeting it at a right
  // angle: the floor, lit strongly near the camera, lights the wall too, over longer paths, so
  // the wall's mixed return reads farther. Without the floor (the plate test above) multipath
  // changes nothing.
  World w;
  w.materials = {Material{"white", {0.8f, 0.8f, 0.8f}, 0.9f, 0.0f}};
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.translation() = Eigen::Vector3d(0, 0, 1.0);
  addBox(w.mesh, T, {2.0, 2.0, 0.001}, 0);
  T.translation() = Eigen::Vector3d(0, 0.15, 0.5);
  addBox(w.mesh, T, {2.0, 0.001, 0.5}, 0);
  const RayCaster caster(w.mesh);
  KinectV2Options clean;
  clean.noise = false;
  clean.edge_filter = false;
  KinectV2Options multipath = clean;
  multipath.multipath = true;
  multipath.multipath_samples = 16;
  const Eigen::Isometry3d I = Eigen::Isometry3d::Identity();
  const cv::Mat direct = KinectV2Model(clean).render(caster, w, I, 0, 0, 1, 1).depth_m;
  const cv::Mat bounced = KinectV2Model(multipath).render(caster, w, I, 0, 0, 1, 1).depth_m;
  double sum = 0;
  int n = 0, farther = 0;
  for (int v = 0; v < 424; ++v)
    for (int u = 200; u < 312; ++u) {
      const float a = direct.at<float>(v, u), b = bounced.at<float>(v, u);
      if (a < 0.99f || b <= 0) continue;  // wall pixels only
      const double y = clean.intrinsics.unproject(u, v, a).y();
      if (y < -0.10 || y > 0.14) continue;
      sum += b - a, ++n, farther += b > a;
    }
  ASSERT_GT(n, 1000);
  EXPECT_GT(sum / n, 0.002);     // millimetres to centimetres, as ToF cameras show in corners
  EXPECT_GT(farther, 0.95 * n);  // a longer path only ever pulls the phase later
}

TEST(RayCaster, ATriangleMetAgainIsWhereTraversalMetIt) {
  TriangleMesh one;
  one.addTriangle(one.addVertex({0, 0, 0}), one.addVertex({1, 0, 0}), one.addVertex({0, 1, 0}), 0);
  const RayCaster single(one);
  const Eigen::Vector3f down(0, 0, -1);
  EXPECT_NEAR(single.intersectTriangle(0, 0, {0.2f, 0.2f, 1.0f}, down), 1.0f, 1e-6f);
  EXPECT_NEAR(single.intersectTriangle(0, 0, {0.2f, 0.2f, -2.0f}, -down), 2.0f, 1e-6f);  // the back face
  EXPECT_EQ(single.intersectTriangle(0, 0, {0.6f, 0.6f, 1.0f}, down), 0.0f);   // beside it
  EXPECT_EQ(single.intersectTriangle(0, 0, {0.2f, 0.2f, -1.0f}, down), 0.0f);  // behind the origin
  EXPECT_EQ(single.intersectTriangle(0, 0, {0.2f, 0.2f, 1.0f}, {1, 0, 0}), 0.0f);  // along its plane
  // On the rail world, every hit of a camera's rays met again, from the same origin.
  const RailCamera scene;
  const auto& [w, caster, T] = scene;
  const PinholeCamera K = KinectV2Options{}.intrinsics;
  int hits = 0, agree = 0;
  for (int v = 0; v < K.height; v += 4)
    for (int u = 0; u < K.width; u += 4) {
      const Eigen::Vector3f o = T.translation().cast<float>();
      const Eigen::Vector3f d = (T.linear() * K.unproject(u, v, 1.0).normalized()).cast<float>();
      const RayHit h = caster.castRayHit(o, d, 6.0f);
      if (h.range <= 0) continue;
      ++hits;
      agree += std::abs(caster.intersectTriangle(h.mesh, h.triangle, o, d) - h.range) < 1e-5f * h.range;
    }
  ASSERT_GT(hits, 10000);
  EXPECT_EQ(agree, hits);
}

/// A moving ToF frame rendered with the moved rays reused (the default) against casting every
/// capture anew, noise off: pixels valid in both, within 0.1 mm, within 1 um, valid in one.
struct ReuseAgreement {
  int both = 0, close = 0, same = 0, one = 0;
  std::uint64_t reused_rays = 0, all_rays = 0;
};
ReuseAgreement reuseAgainstCasting(const RayCaster& caster, const World& w, const std::array<Eigen::Isometry3d, 3>& at) {
  KinectV2Options reuse;
  reuse.noise = false;
  KinectV2Options recast = reuse;
  recast.motion_replane_m = 0;
  ReuseAgreement r;
  const std::uint64_t before = caster.raysCast();
  const cv::Mat a = KinectV2Model(reuse).render(caster, w, at, 0, 0, 1, 1).depth_m;
  r.reused_rays = caster.raysCast() - before;
  const cv::Mat b = KinectV2Model(recast).render(caster, w, at, 0, 0, 1, 1).depth_m;
  r.all_rays = caster.raysCast() - before - r.reused_rays;
  for (int i = 0; i < int(a.total()); ++i) {
    const float za = a.at<float>(i), zb = b.at<float>(i);
    if ((za > 0) != (zb > 0)) ++r.one;
    if (za <= 0 || zb <= 0) continue;
    ++r.both;
    r.close += std::abs(za - zb) < 1e-4f;
    r.same += std::abs(za - zb) < 1e-6f;
  }
  return r;
}

TEST(KinectV2Model, MovedRaysMetWithSeenTrianglesMatchCastingEveryCaptureAnew) {
  // The rail seen by the rig's camera, moving along the track at 0.1 m/s between the three
  // captures (1 and 2 mm): each moved ray of the last capture met exactly with the triangle the
  // first capture saw where it lands (cast again where that cannot be trusted), the middle
  // capture's from the triangles the first and last saw, against casting every capture whole.
  const RailCamera scene;
  const auto& [w, caster, T] = scene;
  std::array<Eigen::Isometry3d, 3> at = {T, T, T};
  at[1].translation().x() += 0.001;
  at[2].translation().x() += 0.002;
  const ReuseAgreement r = reuseAgainstCasting(caster, w, at);
  ASSERT_GT(r.both, 150000);
  EXPECT_GT(r.close, 0.997 * r.both);  // within 0.1 mm
  EXPECT_GT(r.same, 0.99 * r.both);    // within a micrometre: the same triangle, met exactly
  EXPECT_LT(r.one, 0.001 * r.both);    // valid in one and not the other: edge pixels only
  EXPECT_LT(double(r.reused_rays), 0.5 * double(r.all_rays));
  // A middle pose off the line between the others (2.5 mm sideways while the last is 0.2 mm
  // on) is not found from them: meeting its rays with the triangles the others saw would put
  // many on the wrong facet of the stones.
  std::array<Eigen::Isometry3d, 3> off = {T, T, T};
  off[1].translation().y() += 0.0025;
  off[2].translation().x() += 0.0002;
  const ReuseAgreement o = reuseAgainstCasting(caster, w, off);
  ASSERT_GT(o.both, 150000);
  EXPECT_GT(o.close, 0.997 * o.both);
  EXPECT_LT(o.one, 0.001 * o.both);
}

TEST(KinectV2Model, SimdDecodeIsTheScalarDecodeBitForBit) {
  // The rail seen by the rig's camera, still and moving at 0.1 m/s between the captures, with
  // the effects that enter the single-return decode (noise, ambient light's shot noise and
  // saturation, offset, wiggling and warm-up drift) and without noise: the decode four at a time
  // and the edge filter eight at a time give every depth the scalar passes give, to the bit.
  if (!cpuHasAvx2()) GTEST_SKIP() << "no AVX2 on this CPU: the scalar decode is the only one";
  const RailCamera scene;
  const auto& [w, caster, T] = scene;
  std::array<Eigen::Isometry3d, 3> moving = {T, T, T};
  moving[1].translation() += T.linear().col(0) * 0.001;
  moving[2].translation() += T.linear().col(0) * 0.002;
  KinectV2Options lit;
  lit.ambient_nir = 2.0;
  lit.range_offset_mm = 1.5;
  lit.temperature_drift_mm = 2.0;
  lit.wiggling_amplitude_mm = 3.0;
  KinectV2Options clean;
  clean.noise = false;
  for (const KinectV2Options& o : {KinectV2Options{}, lit, clean})
    for (const auto& at : {std::array<Eigen::Isometry3d, 3>{T, T, T}, moving}) {
      KinectV2Options scalar = o;
      scalar.simd = false;
      const cv::Mat a = KinectV2Model(o).render(caster, w, at, 0.5, 0, 42, 3).depth_m;
      const cv::Mat b = KinectV2Model(scalar).render(caster, w, at, 0.5, 0, 42, 3).depth_m;
      ASSERT_GT(cv::countNonZero(a), 150000);
      EXPECT_EQ(std::memcmp(a.data, b.data, a.total() * a.elemSize()), 0)
          << "ambient " << o.ambient_nir << ", noise " << o.noise << ", moving " << !at[2].isApprox(at[0]);
    }
}

TEST(KinectV2Model, SimdColorEncodeIsTheScalarEncodeBitForBit) {
  // The rail seen by the rig's color camera moving 1 cm over the exposure (a blur of several
  // pixels): the encode eight pixels at a time gives every byte the scalar encode gives, with
  // the default noise, with none, and with noise that saturates both ends; and on an image
  // whose width is not a multiple of eight (the row's last pixels scalar).
  if (!cpuHasAvx2()) GTEST_SKIP() << "no AVX2 on this CPU: the scalar encode is the only one";
  const RailCamera scene;
  const auto& [w, caster, T] = scene;
  Eigen::Isometry3d T_close = T;
  T_close.translation() += T.linear().col(0) * 0.01;
  KinectV2Options quiet, loud, narrow;
  quiet.color.noise_dn = 0;
  loud.color.noise_dn = 50;
  narrow.color.intrinsics.width = 637;
  narrow.color.intrinsics.height = 359;
  narrow.color.intrinsics.cx = 318.0;
  narrow.color.intrinsics.cy = 179.0;
  for (const KinectV2Options& o : {KinectV2Options{}, quiet, loud, narrow}) {
    KinectV2Options scalar = o;
    scalar.simd = false;
    const cv::Mat a = KinectV2Model(o).renderColor(caster, w, T, T_close, 42, 3);
    const cv::Mat b = KinectV2Model(scalar).renderColor(caster, w, T, T_close, 42, 3);
    ASSERT_EQ(a.size(), b.size());
    ASSERT_GT(cv::countNonZero(a.reshape(1)), int(a.total()) * 3 / 2);  // most channels lit
    EXPECT_EQ(std::memcmp(a.data, b.data, a.total() * a.elemSize()), 0)
        << "noise " << o.color.noise_dn << " DN, width " << a.cols;
    if (o.color.noise_dn == 50) {  // both ends saturate
      double lo = 0, hi = 0;
      cv::minMaxLoc(a.reshape(1), &lo, &hi);
      EXPECT_EQ(lo, 0.0);
      EXPECT_EQ(hi, 255.0);
    }
  }
}

}  // namespace
}  // namespace scanbench
