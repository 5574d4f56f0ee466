#include "core/ExtrinsicCalibration.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "core/OrganizedCloud.hpp"
#include "core/Pose.hpp"

namespace scanbench {
namespace {

using Vec6 = Eigen::Matrix<double, 6, 1>;
constexpr double kDeg = M_PI / 180;

/// A camera `y` across the cart, 0.55 m up, looking down tilted `roll_deg` about the direction
/// of travel, its image x along the travel.
Eigen::Isometry3d mount(double y, double roll_deg) {
  Eigen::Matrix3d R;
  R.col(0) = Eigen::Vector3d::UnitX();
  R.col(2) = Eigen::AngleAxisd(roll_deg * kDeg, Eigen::Vector3d::UnitX()) * Eigen::Vector3d(0, 0, -1);
  R.col(1) = R.col(2).cross(R.col(0));
  Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
  X.linear() = R;
  X.translation() = Eigen::Vector3d(0.3, y, 0.55);
  return X;
}

/// (rotation about the cart's axes, position along them) of X against the truth.
Vec6 errorOf(const Eigen::Isometry3d& X, const Eigen::Isometry3d& truth) {
  const Eigen::AngleAxisd aa(X.linear() * truth.linear().transpose());
  Vec6 e;
  e.head<3>() = aa.axis() * aa.angle();
  e.tail<3>() = X.translation() - truth.translation();
  return e;
}

struct Case {
  std::vector<Eigen::Isometry3d> truth, nominal;
  std::vector<RigMotion> motions;
  std::vector<CameraMotion> observed;
};

/// 300 rig motions 10 cm along a track that turns and pitches by `turn_rad` (std) a motion;
/// each camera measures its own with 10 urad and 30 um of noise (std, its own axes).
Case makeCase(double turn_rad, unsigned seed) {
  Case c;
  c.truth = {mount(0.75, 30), mount(-0.75, -30)};
  std::mt19937 rng(seed);
  std::normal_distribution<double> n(0.0, 1.0);
  const auto perturb = [&](const Eigen::Isometry3d& X, double deg, double mm) {
    const Eigen::Vector3d w(n(rng), n(rng), n(rng));
    Eigen::Isometry3d P = X;
    P.linear() = expTwist((Vec6() << w * deg * kDeg, Eigen::Vector3d::Zero()).finished()).linear() * X.linear();
    P.translation() += Eigen::Vector3d(n(rng), n(rng), n(rng)) * mm * 1e-3;
    return P;
  };
  for (const auto& X : c.truth) c.nominal.push_back(perturb(X, 0.5, 5.0));
  const double sigma_w = 1e-5, sigma_t = 3e-5;
  for (int k = 0; k < 300; ++k) {
    const Eigen::Vector3d w(n(rng) * 1e-4, n(rng) * turn_rad + 1e-4 * n(rng), n(rng) * turn_rad);
    Eigen::Isometry3d M = expTwist((Vec6() << w, Eigen::Vector3d::Zero()).finished());
    // Along the heading half-way through the motion.
    M.translation() = expTwist((Vec6() << w / 2, Eigen::Vector3d::Zero()).finished()).linear() * Eigen::Vector3d(0.1, 0, 0);
    RigMotion rm;
    rm.T_cartI_cartJ = Eigen::Isometry3d::Identity();
    rm.T_cartI_cartJ.translation().x() = 0.1;
    rm.odometry_m = 0.1 * 1.005;  // a wheel radius 0.5 % off
    c.motions.push_back(rm);
    for (int cam = 0; cam < 2; ++cam) {
      const Eigen::Isometry3d A = c.truth[cam].inverse() * M * c.truth[cam];
      Vec6 noise;
      noise << n(rng) * sigma_w, n(rng) * sigma_w, n(rng) * sigma_w, n(rng) * sigma_t, n(rng) * sigma_t, n(rng) * sigma_t;
      CameraMotion cm;
      cm.motion = k;
      cm.camera = cam;
      cm.T_camI_camJ = A * expTwist(noise);
      cm.information.setZero();
      cm.information.diagonal() << Eigen::Vector3d::Constant(1 / (sigma_w * sigma_w)),
          Eigen::Vector3d::Constant(1 / (sigma_t * sigma_t));
      c.observed.push_back(cm);
    }
  }
  return c;
}

TEST(ExtrinsicCalibration, StraightTrackObservesPitchAndYawAgainstTheTravel) {
  const Case c = makeCase(0.0, 3);
  const ExtrinsicRefinementOptions options;
  const ExtrinsicRefinement r = refineExtrinsics(c.nominal, c.motions, c.observed, options);
  ASSERT_EQ(r.cameras.size(), 2u);
  EXPECT_TRUE(r.converged);
  EXPECT_EQ(r.rig_motions, 300);
  EXPECT_EQ(r.observed_directions, 4);  // pitch and yaw of each camera
  const double prior_rot = options.prior_rotation_deg * kDeg, prior_t = options.prior_translation_mm * 1e-3;
  for (int cam = 0; cam < 2; ++cam) {
    const ExtrinsicEstimate& e = r.cameras[cam];
    EXPECT_EQ(e.motions, 300);
    const Vec6 before = errorOf(c.nominal[cam], c.truth[cam]), after = errorOf(e.T_cart_cam, c.truth[cam]);
    SCOPED_TRACE("camera " + std::to_string(cam));
    for (int k : {1, 2}) {  // pitch, yaw: the direction of travel in the camera
      EXPECT_GT(std::abs(before[k]), 0.05 * kDeg);  // the case is not trivially right
      EXPECT_LT(std::abs(after[k]), 0.01 * kDeg) << "axis " << k;
      EXPECT_LT(e.sigma[k], 0.01 * prior_rot);
      EXPECT_LT(std::abs(after[k]), 4 * e.sigma[k]) << "axis " << k;  // the std is honest
    }
    // The cart's pitching (0.1 mrad a motion) hardly tells the cameras' rolls apart, and
    // nothing shows their common roll or swings a lever arm: those stay the nominal's.
    EXPECT_GT(e.sigma[0], 0.5 * prior_rot);
    EXPECT_NEAR(after[0], before[0], 1e-6);
    for (int k = 3; k < 6; ++k) {
      EXPECT_NEAR(after[k], before[k], 1e-6) << "axis " << k;
      EXPECT_GT(e.sigma[k], 0.9 * prior_t) << "axis " << k;
    }
  }
}

TEST(ExtrinsicCalibration, TurnsAndPitchingObserveAllButTheRigsOwnPlace) {
  // The cart turning and pitching by 5 mrad (std) a motion: rotations about z and y show the
  // cameras' roll against each other and swing their lever arms. What no motion along the
  // heading shows is where the whole rig sits about the cart's x axis: turned about it, and
  // shifted across it (the odometry's 2 % is far too loose to see the shift's effect on the
  // distance). The error left must be only that.
  const Case c = makeCase(5e-3, 4);
  const ExtrinsicRefinementOptions options;
  const ExtrinsicRefinement r = refineExtrinsics(c.nominal, c.motions, c.observed, options);
  EXPECT_TRUE(r.converged);
  EXPECT_EQ(r.observed_directions, 9);
  Eigen::Matrix<double, 12, 1> before, after;
  Eigen::Matrix<double, 12, 3> gauge = Eigen::Matrix<double, 12, 3>::Zero();  // rho, s_y, s_z
  for (int cam = 0; cam < 2; ++cam) {
    SCOPED_TRACE("camera " + std::to_string(cam));
    const ExtrinsicEstimate& e = r.cameras[cam];
    before.segment<6>(6 * cam) = errorOf(c.nominal[cam], c.truth[cam]);
    after.segment<6>(6 * cam) = errorOf(e.T_cart_cam, c.truth[cam]);
    for (int k : {1, 2}) EXPECT_LT(std::abs(after[6 * cam + k]), 0.01 * kDeg) << "axis " << k;
    // Rotations are compared as the motion they give 1 m away.
    gauge(6 * cam, 0) = 1.0;
    gauge.block<3, 1>(6 * cam + 3, 0) = Eigen::Vector3d::UnitX().cross(c.truth[cam].translation());
    gauge(6 * cam + 4, 1) = gauge(6 * cam + 5, 2) = 1.0;
  }
  EXPECT_GT(std::abs(before[0] - before[6]), 0.1 * kDeg);
  EXPECT_LT(std::abs(after[0] - after[6]), 0.02 * kDeg);  // the rolls against each other
  const Eigen::Vector3d fit = gauge.colPivHouseholderQr().solve(after);
  const Eigen::Matrix<double, 12, 1> left = after - gauge * fit;
  const Eigen::Matrix<double, 12, 1> left_before = before - gauge * gauge.colPivHouseholderQr().solve(before);
  EXPECT_GT(left_before.norm(), 5e-3);  // the case is not the gauge alone
  EXPECT_LT(left.norm(), 1.5e-3) << left.transpose();
  for (int k = 0; k < 12; ++k) {
    const double tolerance = k % 6 < 3 ? 0.01 * kDeg : 1e-3;
    EXPECT_LT(std::abs(left[k]), tolerance) << "component " << k;
  }
}

TEST(ExtrinsicCalibration, GroundPlaneIsTheDensestLevelLayerBelowTheCart) {
  // A camera 0.55 m up looking down: ties' tops 0.2 m below the cart's origin, tilted 0.7 deg
  // across. Also in view: a wider level layer 10 cm above the origin (part of the vehicle:
  // too high), a railhead strip 4 cm below it and a tie plate 15 mm above the ties (thinner
  // layers), a rail web (steep).
  const Eigen::Isometry3d X = mount(0.0, 0.0);
  const Eigen::Vector3d up = Eigen::AngleAxisd(0.7 * kDeg, Eigen::Vector3d::UnitX()) * Eigen::Vector3d::UnitZ();
  OrganizedCloud cloud;
  cloud.width = 120;
  cloud.height = 100;
  const std::size_t n = std::size_t(cloud.width) * cloud.height;
  cloud.points.resize(n);
  cloud.normals.resize(n);
  cloud.valid.assign(n, 1);
  cloud.has_normal.assign(n, 1);
  cloud.planar.assign(n, 1);
  std::mt19937 rng(7);
  std::normal_distribution<double> noise(0.0, 0.001);
  const int tie_rows = 35;
  for (int v = 0; v < cloud.height; ++v)
    for (int u = 0; u < cloud.width; ++u) {
      const double x = (u - 60) * 0.005, y = (v - 50) * 0.006;
      Eigen::Vector3d p(x, y, -0.2 + y * std::tan(0.7 * kDeg) + noise(rng)), normal = up;
      if (v < 45) p.z() = 0.10, normal = Eigen::Vector3d::UnitZ();  // the vehicle
      else if (v < 50) p.z() = -0.04;                                // the railhead
      else if (v < 60) p.z() = -0.185, normal = Eigen::Vector3d::UnitZ();  // a tie plate
      else if (v < cloud.height - tie_rows) normal = Eigen::Vector3d::UnitY();  // a web
      const Eigen::Vector3d pc = X.inverse() * p;
      cloud.points[cloud.index(u, v)] = pc.cast<float>();
      cloud.normals[cloud.index(u, v)] = (-(X.linear().transpose() * normal)).cast<float>();  // towards the camera
    }
  const int tie_points = tie_rows * cloud.width;
  const std::optional<GroundPlane> g = findGroundPlane(cloud, X);
  ASSERT_TRUE(g.has_value());
  EXPECT_GT(g->points, tie_points * 95 / 100);
  EXPECT_LE(g->points, tie_points);  // the ties alone
  const Eigen::Vector3d n_cart = X.linear() * g->normal;
  EXPECT_LT(std::acos(std::min(1.0, n_cart.dot(up))), 0.03 * kDeg);  // 4200 points with 1 mm of noise
  EXPECT_NEAR((X * g->point).z(), -0.2 + (X * g->point).y() * std::tan(0.7 * kDeg), 1e-3);
  // With no height cut the vehicle's layer is the densest; asking for more points than the
  // ties have finds none.
  const std::optional<GroundPlane> high = findGroundPlane(cloud, X, -1.0);
  ASSERT_TRUE(high.has_value());
  EXPECT_NEAR((X * high->point).z(), 0.10, 1e-3);
  EXPECT_FALSE(findGroundPlane(cloud, X, -0.05, tie_points + 1).has_value());
}

TEST(ExtrinsicCalibration, BadInputIsRefused) {
  const Case c = makeCase(0.0, 5);
  std::vector<CameraMotion> bad = c.observed;
  bad[0].camera = 2;
  EXPECT_THROW(refineExtrinsics(c.nominal, c.motions, bad, {}), std::invalid_argument);
  ExtrinsicRefinementOptions o;
  o.heading_sigma_floor_mm = 0;
  EXPECT_THROW(refineExtrinsics(c.nominal, c.motions, c.observed, o), std::invalid_argument);
}

}  // namespace
}  // namespace scanbench
