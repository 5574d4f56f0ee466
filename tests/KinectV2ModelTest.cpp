// The sensor model against its specification: noise law on a flat plate, working range,
// determinism across thread counts.
#include <gtest/gtest.h>
#include <tbb/global_control.h>

#include <cmath>

#include "TestWorlds.hpp"
#include "scenes/MeshShapes.hpp"

namespace scanbench {
namespace {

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
  const World w = buildRailWorld(testing::tinyTrack(2.0));
  const RayCaster caster(w.mesh);
  const KinectV2Model sensor{KinectV2Options{}};
  const RigCalibration rig = testing::railRig(w);
  const Eigen::Isometry3d T = testing::cartAt(w, 1.0) * rig.cameras[0].T_cart_cam;
  Frame one, two;
  {
    tbb::global_control c(tbb::global_control::max_allowed_parallelism, 1);
    one = sensor.render(caster, w, T, 0, 0, 42, 3);
  }
  {
    tbb::global_control c(tbb::global_control::max_allowed_parallelism, 2);
    two = sensor.render(caster, w, T, 0, 0, 42, 3);
  }
  EXPECT_EQ(cv::norm(one.depth_m, two.depth_m, cv::NORM_INF), 0.0);
  EXPECT_EQ(cv::norm(one.bgr, two.bgr, cv::NORM_INF), 0.0);
  const Frame other = sensor.render(caster, w, T, 0, 0, 43, 3);
  EXPECT_GT(cv::norm(one.depth_m, other.depth_m, cv::NORM_INF), 0.0);  // the seed matters
  // The rig sees the rail: most pixels valid at ~0.6 m.
  EXPECT_GT(cv::countNonZero(one.depth_m), 512 * 424 * 9 / 10);
}

}  // namespace
}  // namespace scanbench
