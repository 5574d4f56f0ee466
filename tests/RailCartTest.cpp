// The MuJoCo rail cart: stays on the rails, tracks its speed setpoint, reports bad parameters.
#include <gtest/gtest.h>

#include <cstdio>

#include "TestWorlds.hpp"
#include "sim/RailCart.hpp"

namespace scanbench {
namespace {

TEST(RailCart, TracksSpeedAndStaysOnTheRails) {
  RailWorldOptions o = testing::tinyTrack(30.0);
  o.ballast_stones_per_m2 = 0;
  const World world = buildRailWorld(o);
  for (double speed : {0.1, 0.5}) {
    RailCartOptions co;
    co.speed_mps = speed;
    RailCart cart(world.rail, co);
    cart.advanceTo(3.0);  // past the ramp
    const double x0 = cart.T_world_cart().translation().x();
    const double t0 = cart.time();
    for (double t = 3.0; t <= 3.0 + 20.0 / speed * 0.5; t += 0.5) {
      cart.advanceTo(t);
      const Eigen::Isometry3d T = cart.T_world_cart();
      EXPECT_LT(std::abs(T.translation().y()), co.flange_clearance_m);  // within the clearance
      EXPECT_NEAR(T.translation().z(), world.rail.rail_top_z_m, 0.002);  // on the railheads
      EXPECT_NEAR(cart.forwardSpeed(), speed, 0.02 * speed);
    }
    const double mean_speed = (cart.T_world_cart().translation().x() - x0) / (cart.time() - t0);
    EXPECT_NEAR(mean_speed, speed, 0.02 * speed);
  }
}

TEST(RailCart, FollowsACurveWithCantOnAGrade) {
  // 100 m of track: a left-hand curve with cant, a tangent, a right-hand one, on a grade.
  RailWorldOptions o = testing::tinyTrack(110.0);
  o.ballast_stones_per_m2 = 0;
  o.alignment.curves = {{5.0, 10.0, 25.0, 100.0, 60.0}, {60.0, 10.0, 20.0, -80.0, 40.0}};
  o.alignment.grade_percent = 2.0;
  const World world = buildRailWorld(o);
  const TrackAlignment& A = world.rail.alignment;
  RailCartOptions co;
  co.speed_mps = 0.5;
  RailCart cart(world.rail, co);
  double max_offset = 0.0, max_height_error = 0.0;
  cart.advanceTo(3.0);
  double s_before = A.station(cart.T_world_cart().translation()), t_before = cart.time();
  for (double t = 5.0; t <= 3.0 + 100.0 / co.speed_mps; t += 2.0) {
    cart.advanceTo(t);
    const Eigen::Isometry3d T = cart.T_world_cart();
    // The cart frame in track coordinates at its station: centred, on the railheads.
    const double s = A.station(T.translation());
    const Eigen::Vector3d local = A.T_world_track(s).inverse() * T.translation();
    max_offset = std::max(max_offset, std::abs(local.y()));
    max_height_error = std::max(max_height_error, std::abs(local.z() - world.rail.rail_top_z_m));
    // Speed along the track over each 10 m, through tangent, spiral and body alike (a guard
    // striking the rail at a curve's entry slows the cart by a few per cent for a second; on
    // the 80 m curve the guards' rubbing holds it 1.6 % under its setpoint).
    if (s - s_before >= 10.0) {
      EXPECT_NEAR((s - s_before) / (t - t_before), co.speed_mps, 0.02 * co.speed_mps) << "station " << s;
      s_before = s, t_before = t;
    }
  }
  EXPECT_LT(max_offset, co.flange_clearance_m);
  EXPECT_LT(max_height_error, 0.002);
  EXPECT_GT(A.station(cart.T_world_cart().translation()), 100.0);  // through both curves
}

TEST(RailCart, DippedJointsGiveVerticalBumps) {
  RailWorldOptions o = testing::tinyTrack(20.0);
  o.ballast_stones_per_m2 = 0;
  o.first_joint_x_m = 8.0;  // one joint on the way (the next is 11.9 m on)
  o.joint_dip_m = 0.002;
  const World world = buildRailWorld(o);
  RailCartOptions co;
  co.speed_mps = 0.5;
  RailCart cart(world.rail, co);
  cart.advanceTo(3.0);
  // The cart origin (midway between the axles) against its station: level away from the
  // joint, half the dip under it when one axle is at the joint, all of it never.
  double level_max = 0, deepest = 0, deepest_at = 0;
  double accel_near = 0, accel_far = 0;
  int near = 0, far = 0;
  const double z0 = cart.T_world_cart().translation().z();
  for (double t = 3.0; t < 3.0 + 12.0 / co.speed_mps; t += 0.01) {
    cart.advanceTo(t);
    const Eigen::Vector3d p = cart.T_world_cart().translation();
    const double dz = p.z() - z0, from_joint = std::abs(p.x() - 8.0);
    const double a = std::abs(cart.specificForce().z() - 9.81);
    if (from_joint > co.wheelbase_m / 2 + 0.4) {
      level_max = std::max(level_max, std::abs(dz));
      accel_far = std::max(accel_far, a), ++far;
    } else {
      if (dz < deepest) deepest = dz, deepest_at = p.x();
      accel_near = std::max(accel_near, a), ++near;
    }
  }
  ASSERT_GT(near, 100);
  ASSERT_GT(far, 100);
  std::printf("2 mm dipped joint at 0.5 m/s: cart origin %.3f mm deepest, %.3f m from the joint; |a_z| %.4f m/s^2 "
              "near it, %.4f away\n", deepest * 1e3, std::abs(deepest_at - 8.0), accel_near, accel_far);
  EXPECT_LT(level_max, 0.1e-3);
  EXPECT_NEAR(deepest, -0.5 * o.joint_dip_m, 0.3e-3);
  EXPECT_NEAR(std::abs(deepest_at - 8.0), co.wheelbase_m / 2, 0.1);  // an axle over the joint
  EXPECT_GT(accel_near, 3 * accel_far);  // the bump shows in the accelerometer
}

TEST(RailCart, BadParametersAreErrors) {
  const World world = buildRailWorld(testing::tinyTrack(3.0));
  RailCartOptions co;
  co.timestep_s = 0.0;
  EXPECT_THROW(RailCart(world.rail, co), std::invalid_argument);
  co = RailCartOptions{};
  co.body_mass_kg = -1;
  EXPECT_THROW(RailCart(world.rail, co), std::invalid_argument);
}

TEST(RailCart, ModelIsValidMjcf) {
  const World world = buildRailWorld(testing::tinyTrack(3.0));
  const std::string xml = railCartXml(world.rail, RailCartOptions{});
  EXPECT_NE(xml.find("<freejoint"), std::string::npos);
  EXPECT_NE(xml.find("<velocity"), std::string::npos);
  RailCart cart(world.rail, RailCartOptions{});  // loads
  EXPECT_DOUBLE_EQ(cart.time(), 0.0);
}

}  // namespace
}  // namespace scanbench
