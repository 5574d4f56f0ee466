// The lens models, the color camera (its own pose, exposure blur) and the registration of color
// to depth; EXR depth frames.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>

#include "TestWorlds.hpp"
#include "core/Calibration.hpp"
#include "core/ColorRegistration.hpp"
#include "core/DepthExr.hpp"
#include "core/Error.hpp"
#include "scenes/MeshShapes.hpp"
#include "sim/KeyedRandom.hpp"
#include "sim/ValueNoise.hpp"

namespace scanbench {
namespace {

TEST(CameraModel, DistortionRoundTripsOverTheImage) {
  const PinholeCamera K;  // the factory depth lens: k1 0.09, k2 -0.27, k3 0.095
  ASSERT_TRUE(K.hasDistortion());
  double worst = 0;
  for (int v = 0; v < K.height; v += 7)
    for (int u = 0; u < K.width; u += 7) {
      const Eigen::Vector3d p = K.unproject(u, v, 1.7);
      EXPECT_DOUBLE_EQ(p.z(), 1.7);
      worst = std::max(worst, (K.project(p) - Eigen::Vector2d(u, v)).norm());
    }
  EXPECT_LT(worst, 1e-6);
  // The lens bends: a corner pixel's ray differs from the pinhole's by pixels, not nothing.
  const Eigen::Vector2d pinhole = K.undistorted().project(K.unproject(0, 0, 1.0));
  EXPECT_GT(pinhole.norm(), 20.0);  // 25 px at the corner
  std::string error;
  PinholeCamera folded = K;
  folded.k1 = -1.5;
  EXPECT_FALSE(folded.IsValid(&error));
  EXPECT_NE(error.find("fold"), std::string::npos);
  // A lens whose distortion peaks inside the corners' radius folds them too (k1 -0.2 peaks
  // at a distorted radius of 0.86; the corner lies at 0.92).
  PinholeCamera peaked = K.undistorted();
  peaked.k1 = -0.2;
  EXPECT_FALSE(peaked.IsValid(&error));
  // Tangential terms round-trip as well, and a point beyond the turn projects outside.
  PinholeCamera tangential = K;
  tangential.p1 = 0.002;
  tangential.p2 = -0.0015;
  ASSERT_TRUE(tangential.IsValid(&error)) << error;
  double worst_t = 0;
  for (int v = 0; v < K.height; v += 13)
    for (int u = 0; u < K.width; u += 13)
      worst_t = std::max(worst_t, (tangential.project(tangential.unproject(u, v, 0.8)) - Eigen::Vector2d(u, v)).norm());
  EXPECT_LT(worst_t, 1e-6);
  PinholeCamera barrel = K.undistorted();
  barrel.k1 = -0.1;
  ASSERT_TRUE(barrel.IsValid(&error)) << error;
  const Eigen::Vector2d far = barrel.project(Eigen::Vector3d(2.5, 0, 1));  // 68 deg off axis
  EXPECT_TRUE(far.x() < 0 || far.x() > K.width) << far.transpose();
}

TEST(CameraModel, ProjectionJacobianMatchesFiniteDifferences) {
  PinholeCamera K;  // radial factory lens, plus tangential terms so that every term is exercised
  K.p1 = 0.002;
  K.p2 = -0.0015;
  double worst = 0;
  for (int v = 3; v < K.height; v += 37)
    for (int u = 5; u < K.width; u += 41) {
      const Eigen::Vector3d p = K.unproject(u, v, 0.9);
      const Eigen::Matrix<double, 2, 3> J = K.projectJacobian(p);
      for (int k = 0; k < 3; ++k) {
        const double h = 1e-6;
        const Eigen::Vector3d e = Eigen::Vector3d::Unit(k) * h;
        const Eigen::Vector2d numeric = (K.project(p + e) - K.project(p - e)) / (2 * h);
        worst = std::max(worst, (numeric - J.col(k)).norm() / J.norm());
      }
    }
  EXPECT_LT(worst, 1e-6);
}

TEST(Calibration, DistortionAndColorCameraRoundTrip) {
  const std::string dir = testing::tempDir("calibration");
  RigCalibration rig;
  CameraCalibration c;
  c.color = ColorCameraCalibration{kinectV2ColorIntrinsics(), KinectColorOptions{}.T_depth_color()};
  rig.cameras.push_back(c);
  writeCalibration(dir + "/calibration.yaml", rig);
  const RigCalibration back = readCalibration(dir + "/calibration.yaml");
  ASSERT_EQ(back.cameras.size(), 1u);
  const PinholeCamera& k = back.cameras[0].intrinsics;
  for (const auto& [a, b] : {std::pair{k.fx, c.intrinsics.fx}, {k.fy, c.intrinsics.fy}, {k.cx, c.intrinsics.cx},
                             {k.cy, c.intrinsics.cy}, {k.k1, c.intrinsics.k1}, {k.k2, c.intrinsics.k2},
                             {k.k3, c.intrinsics.k3}, {k.p1, c.intrinsics.p1}, {k.p2, c.intrinsics.p2}})
    EXPECT_DOUBLE_EQ(a, b);
  ASSERT_TRUE(back.cameras[0].color.has_value());
  EXPECT_EQ(back.cameras[0].color->intrinsics.width, 1920);
  EXPECT_NEAR(back.cameras[0].color->T_depth_color.translation().x(), 0.052, 1e-12);
  // A file without distortion fields is a pinhole camera (as plain TUM calibrations are).
  std::ofstream(dir + "/pinhole.yaml") << "%YAML:1.0\ndepth_scale: 5000\ncameras:\n"
                                          "  - { name: cam0, width: 640, height: 480, fx: 525, fy: 525,"
                                          " cx: 319.5, cy: 239.5, T_cart_cam: !!opencv-matrix { rows: 4,"
                                          " cols: 4, dt: d, data: [1,0,0,0, 0,1,0,0, 0,0,1,0, 0,0,0,1] },"
                                          " clock_offset_s: 0 }\n";
  const RigCalibration pinhole = readCalibration(dir + "/pinhole.yaml");
  EXPECT_FALSE(pinhole.cameras[0].intrinsics.hasDistortion());
  EXPECT_FALSE(pinhole.cameras[0].color.has_value());
}

/// A wall at z = 1 m, red for x < 0 and blue for x > 0, and optionally a box 0.4 m in front.
World wallWorld(bool box) {
  World w;
  w.materials = {Material{"red", {0.8f, 0.05f, 0.05f}, 0.5f, 0.0f}, Material{"blue", {0.05f, 0.05f, 0.8f}, 0.5f, 0.0f},
                 Material{"box", {0.05f, 0.8f, 0.05f}, 0.5f, 0.0f}};
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.translation() = Eigen::Vector3d(-1.0, 0, 1.0);
  addBox(w.mesh, T, {1.0, 2.0, 0.001}, 0);
  T.translation() = Eigen::Vector3d(1.0, 0, 1.0);
  addBox(w.mesh, T, {1.0, 2.0, 0.001}, 1);
  if (box) {
    T.translation() = Eigen::Vector3d(0.0, 0, 0.6);
    addBox(w.mesh, T, {0.05, 0.05, 0.05}, 2);
  }
  return w;
}

TEST(ColorCamera, RegisteredColorLandsOnTheRightSurface) {
  const World w = wallWorld(true);
  const RayCaster caster(w.mesh);
  KinectV2Options o;
  o.model = "gaussian";
  o.noise = false;
  o.color.noise_dn = 0;
  const KinectV2Model sensor(o);
  const Eigen::Isometry3d I = Eigen::Isometry3d::Identity();
  const Frame f = sensor.render(caster, w, I, 0, 0, 1, 1);
  const cv::Mat color = sensor.renderColor(caster, w, I, I, 1, 1);
  const ColorCameraCalibration cc{o.color.intrinsics, o.color.T_depth_color()};
  const cv::Mat reg = registerColorToDepth(f.depth_m, o.intrinsics, color, cc);
  ASSERT_EQ(reg.size(), f.depth_m.size());
  const Eigen::Vector3d C = cc.T_depth_color.translation();
  int right = 0, wrong = 0, hidden_black = 0, hidden = 0, visible_black = 0, visible = 0;
  for (int v = 0; v < reg.rows; ++v)
    for (int u = 0; u < reg.cols; ++u) {
      const float z = f.depth_m.at<float>(v, u);
      if (z <= 0) continue;
      const Eigen::Vector3d p = o.intrinsics.unproject(u, v, z);
      const cv::Vec3b c = reg.at<cv::Vec3b>(v, u);
      // Whether the box hides p from the color camera: the segment C -> p crosses its slab.
      const double s = (0.55 - C.z()) / (p.z() - C.z());
      const Eigen::Vector3d at_front = C + s * (p - C);
      const double s2 = (0.65 - C.z()) / (p.z() - C.z());
      const Eigen::Vector3d at_back = C + s2 * (p - C);
      const auto inside = [](const Eigen::Vector3d& q) { return std::abs(q.x()) < 0.05 && std::abs(q.y()) < 0.05; };
      const bool on_wall = p.z() > 0.9;
      if (!on_wall) continue;
      // The color camera sees less vertically (53.8 against 60 deg): rows beyond it stay black.
      const Eigen::Vector2d in_color = cc.intrinsics.project(cc.T_depth_color.inverse() * p);
      if (in_color.x() < 1 || in_color.y() < 1 || in_color.x() > cc.intrinsics.width - 2 ||
          in_color.y() > cc.intrinsics.height - 2)
        continue;
      const bool occluded = inside(at_front) || inside(at_back);
      const bool margin = std::abs(at_front.x()) < 0.06 && std::abs(at_front.y()) < 0.06 &&
                          !(std::abs(at_front.x()) < 0.04 && std::abs(at_front.y()) < 0.04);
      if (margin && !occluded) continue;  // within a pixel or two of the shadow's outline
      const bool black = c == cv::Vec3b(0, 0, 0);
      if (occluded) {
        ++hidden;
        hidden_black += black;
        continue;
      }
      ++visible;
      visible_black += black;
      if (std::abs(p.x()) < 0.01 || black) continue;
      const bool red = c[2] > 2 * c[0];
      (p.x() < 0) == red ? ++right : ++wrong;
    }
  EXPECT_GT(hidden, 500);
  EXPECT_GT(hidden_black, 0.9 * hidden);      // the box's shadow, seen from the color camera
  EXPECT_LT(visible_black, 0.01 * visible);
  EXPECT_GT(right, 100000);
  EXPECT_LT(wrong, 0.001 * right);
}

/// 10-90 % width (pixels) of the dark-to-bright step along the middle row.
double stepWidth(const cv::Mat& bgr) {
  const int v = bgr.rows / 2;
  std::vector<double> g(bgr.cols);
  for (int u = 0; u < bgr.cols; ++u) g[u] = bgr.at<cv::Vec3b>(v, u)[1];
  const double lo = g[bgr.cols / 4], hi = g[3 * bgr.cols / 4];
  int a = -1, b = -1;
  for (int u = bgr.cols / 4; u < 3 * bgr.cols / 4; ++u) {
    if (a < 0 && g[u] > lo + 0.1 * (hi - lo)) a = u;
    if (b < 0 && g[u] > lo + 0.9 * (hi - lo)) b = u;
  }
  return b - a;
}

TEST(ValueNoise, BatchIsTheScalarNoiseBitForBitAndContinuousAcrossCells) {
  // Points over +-50 m (negative cells, where floor differs from truncation), some exactly on
  // lattice planes, in batches of sizes that leave a scalar remainder.
  std::vector<float> x, y, z;
  std::vector<std::uint32_t> seed;
  for (std::uint64_t i = 0; i < 20003; ++i) {
    const auto coordinate = [&](std::uint64_t salt) {
      const double u = uniform01(splitmix64(i * 3 + salt));
      return i % 7 == 0 ? float(std::floor(u * 100 - 50) * 0.004) : float(u * 100 - 50);
    };
    x.push_back(coordinate(0));
    y.push_back(coordinate(1));
    z.push_back(coordinate(2));
    seed.push_back(std::uint32_t(splitmix64(i)));
  }
  std::vector<float> batch(x.size());
  for (std::size_t first = 0; first < x.size();) {
    const int n = int(std::min<std::size_t>(1 + first % 61, x.size() - first));
    valueNoiseBatch(&x[first], &y[first], &z[first], &seed[first], n, 1 / 0.004f, &batch[first]);
    first += std::size_t(n);
  }
  double sum = 0;
  for (std::size_t i = 0; i < x.size(); ++i) {
    const float one = valueNoise(Eigen::Vector3f(x[i], y[i], z[i]), 1 / 0.004f, seed[i]);
    ASSERT_EQ(std::memcmp(&one, &batch[i], sizeof(float)), 0) << "point " << i << ": " << one << " vs " << batch[i];
    ASSERT_GE(one, -1.0f);
    ASSERT_LT(one, 1.0f);
    sum += one;
  }
  EXPECT_NEAR(sum / double(x.size()), 0.0, 0.02);
  // Continuous: across a lattice plane the value changes by no more than its slope allows.
  float worst = 0;
  for (int i = 0; i < 1000; ++i) {
    const float c = 0.004f * float(i - 500);
    const Eigen::Vector3f below(c - 1e-6f, 0.0013f * float(i), -0.0021f), above(c + 1e-6f, 0.0013f * float(i), -0.0021f);
    worst = std::max(worst, std::abs(valueNoise(above, 1 / 0.004f, 5) - valueNoise(below, 1 / 0.004f, 5)));
  }
  EXPECT_LT(worst, 2e-3f);
  std::printf("value noise batch: %s path\n", valueNoiseUsesAvx2() ? "AVX2" : "scalar");
}

TEST(ColorCamera, MotionDuringExposureBlursByTheImageMotion) {
  World w;
  w.materials = {Material{"dark", {0.02f, 0.02f, 0.02f}, 0.5f, 0.0f}, Material{"bright", {0.8f, 0.8f, 0.8f}, 0.5f, 0.0f}};
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.translation() = Eigen::Vector3d(-0.948, 0, 1.0);  // the step faces the color camera (x 0.052)
  addBox(w.mesh, T, {1.0, 2.0, 0.001}, 0);
  T.translation() = Eigen::Vector3d(1.052, 0, 1.0);
  addBox(w.mesh, T, {1.0, 2.0, 0.001}, 1);
  for (auto& m : w.materials) m.texture_contrast = 0;
  const RayCaster caster(w.mesh);
  KinectV2Options o;
  o.color.noise_dn = 0;
  const KinectV2Model sensor(o);
  const Eigen::Isometry3d open = Eigen::Isometry3d::Identity();
  Eigen::Isometry3d close = open;
  close.translation().x() = 0.008;  // 8 mm during the exposure: 1081 x 0.008 / 1.0 = 8.6 px
  const double still = stepWidth(sensor.renderColor(caster, w, open, open, 1, 1));
  const double moving = stepWidth(sensor.renderColor(caster, w, open, close, 1, 1));
  EXPECT_LE(still, 1.0);
  // A box blur of length L spreads a step's 10-90 % over 0.8 L.
  EXPECT_NEAR(moving, 0.8 * 1081.37 * 0.008, 1.5);
}

TEST(DepthExr, ChannelsRoundTripAndCorruptFilesAreNamed) {
  const World w = wallWorld(true);
  const RayCaster caster(w.mesh);
  const KinectV2Model sensor{KinectV2Options{}};
  const Frame f = sensor.render(caster, w, Eigen::Isometry3d::Identity(), 0, 0, 1, 1);
  const std::string dir = testing::tempDir("exr");
  const std::vector<char> bytes = encodeDepthExr(f);
  std::ofstream(dir + "/f.exr", std::ios::binary).write(bytes.data(), std::streamsize(bytes.size()));
  EXPECT_EQ(cv::norm(readDepthExr(dir + "/f.exr"), f.depth_m, cv::NORM_INF), 0.0);
  EXPECT_EQ(cv::norm(readDepthExrChannel(dir + "/f.exr", "Z_true"), f.depth_true_m, cv::NORM_INF), 0.0);
  EXPECT_EQ(cv::norm(readDepthExrChannel(dir + "/f.exr", "amplitude"), f.amplitude, cv::NORM_INF), 0.0);
  const cv::Mat material = readDepthExrChannel(dir + "/f.exr", "material");
  EXPECT_EQ(cv::norm(material, f.material, cv::NORM_INF), 0.0);
  EXPECT_EQ(material.at<std::uint16_t>(212, 256), 2);  // the box, in the middle of the image
  EXPECT_EQ(cv::norm(readDepthExrChannel(dir + "/f.exr", "defect"), f.defect, cv::NORM_INF), 0.0);
  std::ofstream(dir + "/cut.exr", std::ios::binary).write(bytes.data(), std::streamsize(bytes.size() / 2));
  try {
    readDepthExr(dir + "/cut.exr");
    FAIL() << "a truncated EXR must not read";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("cut.exr"), std::string::npos) << e.what();
  }
}

TEST(DepthExr, DefectPixelsCarryTheirTruthId) {
  RailWorldOptions o = testing::tinyTrack();
  o.raised_spikes = {{2, 0, 0, 15.0}};  // tie 2, left rail, gauge side
  o.railhead_objects = {{1.0, 1, 30.0}};
  const World w = buildRailWorld(o);
  ASSERT_EQ(w.defects.size(), 2u);
  const RayCaster caster(w.mesh);
  const KinectV2Model sensor{KinectV2Options{}};
  const RigCalibration rig = testing::railRig(w);
  std::array<int, 3> count{};
  for (int c = 0; c < 2; ++c) {
    const Frame f = sensor.render(caster, w, testing::cartAt(w, w.defects[c].position.x()) * rig.cameras[c].T_cart_cam,
                                  0, c, 1, 1);
    for (int i = 0; i < int(f.defect.total()); ++i) {
      const int id = f.defect.at<std::uint16_t>(i);
      ASSERT_LE(id, 2);
      ++count[id];
    }
  }
  // Each defect in view of the camera on its rail covers pixels labelled with its id + 1.
  EXPECT_GT(count[1], 30);
  EXPECT_GT(count[2], 30);
  EXPECT_GT(count[0], 400000);
}

}  // namespace
}  // namespace scanbench
