// The MuJoCo rail cart: stays on the rails, tracks its speed setpoint, reports bad parameters.
#include <gtest/gtest.h>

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
