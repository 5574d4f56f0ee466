// Registration recovers known rig poses from perturbed starts, on rendered Kinect frames.
#include <gtest/gtest.h>

#include "TestWorlds.hpp"
#include "core/PointMap.hpp"
#include "core/Registration.hpp"

namespace scanbench {
namespace {

struct PoseError {
  double translation_m;
  double rotation_rad;
};
PoseError error(const Eigen::Isometry3d& estimate, const Eigen::Isometry3d& truth) {
  const Eigen::Isometry3d E = truth.inverse() * estimate;
  return {E.translation().norm(), Eigen::AngleAxisd(E.rotation()).angle()};
}

class RegistrationTest : public testing::TinyTrackSuite {
 protected:
  RigView view(const Eigen::Isometry3d& T_world_cart, int index) {
    const RigCalibration rig = testing::railRig(*world_);
    return makeRigView(testing::renderRig(*world_, *caster_, sensor_, rig, T_world_cart, index), rig, {});
  }
};

TEST_F(RegistrationTest, FrameToFrameRecoversMotionFromPerturbedStarts) {
  const Eigen::Isometry3d T_a = testing::cartAt(*world_, 1.0);
  Eigen::Isometry3d T_b = testing::cartAt(*world_, 1.05);  // 5 cm on, as 0.1 m/s at 2 FPS
  T_b.rotate(Eigen::AngleAxisd(0.002, Eigen::Vector3d(0.3, 1.0, 0.2).normalized()));
  const RigView a = view(T_a, 0), b = view(T_b, 1);
  // Starts off by up to 1 cm and 10 mrad, each direction in turn; the target's nearest pixel
  // or its surface interpolated where the source point projects.
  for (bool subpixel : {false, true}) {
    IcpOptions options;
    options.subpixel_target = subpixel;
    for (int axis = 0; axis < 6; ++axis) {
      for (double sign : {-1.0, 1.0}) {
        Eigen::Isometry3d init = T_b;
        if (axis < 3) init.translation()[axis] += sign * 0.01;
        else init.rotate(Eigen::AngleAxisd(sign * 0.01, Eigen::Vector3d::Unit(axis - 3)));
        const RegistrationResult r = registerToFrame(b, a, T_a, init, options);
        ASSERT_TRUE(r.ok) << r.failure;
        const PoseError e = error(r.T_map_cart, T_b);
        EXPECT_LT(e.translation_m, 0.5e-3) << "axis " << axis << " sign " << sign << " subpixel " << subpixel;
        EXPECT_LT(e.rotation_rad, 0.5e-3) << "axis " << axis << " sign " << sign << " subpixel " << subpixel;
        EXPECT_GT(r.inlier_ratio, 0.8);
      }
    }
  }
}

TEST_F(RegistrationTest, CoarseLevelsStopWithinTheirNoise) {
  // The coarse levels' early stop saves iterations and leaves the finest level the same basin
  // to converge in, from starts off along and across the track and in yaw. (Nearest-pixel
  // association has minima tens of um and urad apart, each start's own: on this sparse test
  // track both stay 370-410 um and 55-130 urad from the truth.)
  const Eigen::Isometry3d T_a = testing::cartAt(*world_, 1.0);
  const Eigen::Isometry3d T_b = testing::cartAt(*world_, 1.05);
  const RigView a = view(T_a, 0), b = view(T_b, 1);
  IcpOptions every;
  every.coarse_stop_variances = 0;
  int saved = 0;
  for (int k = 0; k < 4; ++k) {
    Eigen::Isometry3d init = T_b;
    init.translation() += Eigen::Vector3d(k % 2 ? 0.008 : -0.006, k < 2 ? 0.003 : -0.002, 0.0);
    init.rotate(Eigen::AngleAxisd(k < 2 ? 0.004 : -0.003, Eigen::Vector3d::UnitZ()));
    const RegistrationResult stopped = registerToFrame(b, a, T_a, init, IcpOptions{});
    const RegistrationResult full = registerToFrame(b, a, T_a, init, every);
    ASSERT_TRUE(stopped.ok) << stopped.failure;
    ASSERT_TRUE(full.ok) << full.failure;
    saved += full.iterations - stopped.iterations;
    const PoseError apart = error(stopped.T_map_cart, full.T_map_cart);
    EXPECT_LT(apart.translation_m, 60e-6) << "start " << k;
    EXPECT_LT(apart.rotation_rad, 60e-6) << "start " << k;
    EXPECT_LT(error(stopped.T_map_cart, T_b).translation_m, 0.5e-3) << "start " << k;
    EXPECT_LT(error(stopped.T_map_cart, T_b).rotation_rad, 0.2e-3) << "start " << k;
  }
  EXPECT_GE(saved, 30) << "iterations saved over the four starts";
  IcpOptions bad;
  bad.coarse_stop_variances = -1;
  std::string message;
  EXPECT_FALSE(bad.IsValid(&message));
  EXPECT_NE(message.find("coarse_stop_variances"), std::string::npos) << message;
}

TEST_F(RegistrationTest, FrameToMapRecoversPose) {
  // Map from two views with their true poses; a third view registered into it.
  const RigCalibration rig = testing::railRig(*world_);
  VoxelAccumulator acc(0.005);
  for (int k = 0; k < 3; ++k) {
    const Eigen::Isometry3d T = testing::cartAt(*world_, 0.9 + 0.1 * k);
    const RigView v = view(T, 10 + k);
    for (std::size_t c = 0; c < v.clouds.size(); ++c)
      acc.integrate(v.clouds[c], T * rig.cameras[c].T_cart_cam, 2);
  }
  const PointMap map(acc.points());
  const Eigen::Isometry3d T_true = testing::cartAt(*world_, 1.03);
  const RigView v = view(T_true, 20);
  Eigen::Isometry3d init = T_true;
  init.translation() += Eigen::Vector3d(0.006, -0.004, 0.003);
  init.rotate(Eigen::AngleAxisd(0.004, Eigen::Vector3d::UnitZ()));
  const RegistrationResult r = registerToMap(v, map, init, IcpOptions{});
  ASSERT_TRUE(r.ok) << r.failure;
  const PoseError e = error(r.T_map_cart, T_true);
  EXPECT_LT(e.translation_m, 0.5e-3);
  EXPECT_LT(e.rotation_rad, 0.5e-3);
}

TEST_F(RegistrationTest, NoOverlapIsReportedAsFailure) {
  // Started at its true pose 1.5 m further along, the source shares nothing with the target.
  const RigView a = view(testing::cartAt(*world_, 0.5), 0);
  const RigView b = view(testing::cartAt(*world_, 2.0), 1);
  const RegistrationResult r =
      registerToFrame(b, a, testing::cartAt(*world_, 0.5), testing::cartAt(*world_, 2.0), IcpOptions{});
  EXPECT_FALSE(r.ok);
  EXPECT_FALSE(r.failure.empty());
}

TEST(IcpOptions, RejectsInconsistentLevels) {
  IcpOptions o;
  o.max_correspondence_m = {0.01};
  std::string error;
  EXPECT_FALSE(o.IsValid(&error));
  EXPECT_FALSE(error.empty());
}

}  // namespace
}  // namespace scanbench
