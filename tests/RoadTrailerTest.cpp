// The MuJoCo road trailer: tracks the tow vehicle's speed profile, stays in its lane, rides
// rougher roads harder, reports bad parameters; and the speed profile itself.
#include <gtest/gtest.h>

#include <cmath>

#include <mujoco/mujoco.h>

#include <opencv2/core.hpp>

#include "scenes/RoadWorld.hpp"
#include "sim/RoadTrailer.hpp"

namespace scanbench {
namespace {

/// An ISO 8608 road of `iso_class` from 2 m before x = 0 to `length_m`, 1.5 m either side.
SampledRoadSurface gridRoad(const std::string& iso_class, double length_m, std::uint64_t seed) {
  return SampledRoadSurface(iso8608Surface(iso_class, 0.01, 10.0, 45.0, seed), -2.0, length_m, -1.5, 1.5, 0.02);
}

TEST(SpeedProfile, IntegratesItsKnots) {
  const SpeedProfile p(SpeedKnots{{0, 0}, {2, 0.4}, {10, 0.4}, {12, 0}, {15, 0}, {17, 0.4}});
  EXPECT_DOUBLE_EQ(p.speedAt(1), 0.2);
  EXPECT_DOUBLE_EQ(p.speedAt(13), 0.0);
  EXPECT_DOUBLE_EQ(p.speedAt(100), 0.4);
  EXPECT_NEAR(p.distanceAt(2), 0.4, 1e-12);
  EXPECT_NEAR(p.distanceAt(12), 0.4 + 3.2 + 0.4, 1e-12);
  EXPECT_NEAR(p.distanceAt(15), 4.0, 1e-12);
  for (double d : {0.1, 0.4, 2.0, 4.0 + 1e-9, 4.2, 9.0})
    EXPECT_NEAR(p.distanceAt(p.timeAtDistance(d)), d, 1e-9) << d;
  EXPECT_TRUE(std::isinf(p.stopTime()));
  EXPECT_DOUBLE_EQ(SpeedProfile(SpeedKnots{{0, 0.5}, {4, 0}}).stopTime(), 4.0);
  EXPECT_TRUE(std::isinf(SpeedProfile(SpeedKnots{{0, 0.5}, {4, 0}}).timeAtDistance(1.01)));
  EXPECT_THROW(SpeedProfile(SpeedKnots{{1, 0.1}}), std::invalid_argument);           // not from t = 0
  EXPECT_THROW(SpeedProfile(SpeedKnots{{0, 0.1}, {0, 0.2}}), std::invalid_argument);  // times not increasing
  EXPECT_THROW(SpeedProfile(SpeedKnots{{0, -0.1}}), std::invalid_argument);
  EXPECT_THROW(SpeedProfile(SpeedKnots{{0, 0}, {5, 0}}), std::invalid_argument);      // never moves
}

TEST(RoadTrailer, FollowsTheSpeedProfileInItsLane) {
  const SampledRoadSurface road = gridRoad("B", 40.0, 3);
  RoadTrailerOptions o;
  // Accelerate, cruise, brake to a stop, stand, go on faster.
  o.speed_profile = SpeedKnots{{0, 0}, {2, 0.4}, {20, 0.4}, {22, 0}, {25, 0}, {28, 1.0}};
  RoadTrailer trailer(o, std::cref(road));
  const SpeedProfile profile = o.profile();
  double max_lateral = 0, max_yaw = 0;
  Eigen::Vector3d steady_force = Eigen::Vector3d::Zero();
  int steady_samples = 0;
  Eigen::Vector3d p_before = trailer.T_world_cart().translation();
  for (double t = 0.5; t <= 34.0; t += 0.5) {
    trailer.advanceTo(t);
    const Eigen::Isometry3d T = trailer.T_world_cart();
    max_lateral = std::max(max_lateral, std::abs(T.translation().y()));
    max_yaw = std::max(max_yaw, std::abs(std::atan2(T.linear()(1, 0), T.linear()(0, 0))));
    // Distance over each half second against the profile's where it holds its speed (2 %);
    // through speed changes the hitch's compliance lets the trailer lag or run on by mm.
    const double moved = (T.translation() - p_before).head<2>().norm();
    const double expected = profile.distanceAt(t) - profile.distanceAt(t - 0.5);
    const bool steady = profile.speedAt(t) == profile.speedAt(t - 1.0) && t > 4.0;
    if (steady) {
      EXPECT_NEAR(moved, expected, std::max(0.02 * expected, 5e-4)) << "t = " << t;
      steady_force += trailer.specificForce();
      ++steady_samples;
    }
    EXPECT_NEAR(T.translation().x() - o.start_x_m, profile.distanceAt(t), 0.02) << "t = " << t;
    p_before = T.translation();
    // The cart frame stays on the road (static sag is preloaded out; bumps move it by mm).
    const double ground = 0.5 * (road(T.translation().x(), 0.9) + road(T.translation().x(), -0.9));
    EXPECT_NEAR(T.translation().z(), ground, 0.03) << "t = " << t;
  }
  EXPECT_LT(max_lateral, 0.02);
  EXPECT_LT(max_yaw, 0.01);
  EXPECT_GT(trailer.windowsFilled(), 3);  // the height field followed it
  // The IMU at constant speed: gravity only, on average (the hitch pulls as the tyres roll).
  steady_force /= steady_samples;
  EXPECT_NEAR(steady_force.x(), 0.0, 0.05);
  EXPECT_NEAR(steady_force.y(), 0.0, 0.05);
  EXPECT_NEAR(steady_force.z(), 9.81, 0.05);
  // Wheel encoders: the left wheel turned through the distance covered.
  const double travelled = trailer.T_world_cart().translation().x() - o.start_x_m;
  EXPECT_NEAR(trailer.encoderWheelAngle(0) * o.wheel_radius_m, travelled, 0.01 * travelled);
}

/// Std of the body's vertical specific force over 16 s at 1 m/s on a road of `iso_class`.
double verticalAccelerationStd(const std::string& iso_class) {
  const SampledRoadSurface road = gridRoad(iso_class, 40.0, 5);
  RoadTrailerOptions o;
  o.speed_mps = 1.0;
  RoadTrailer trailer(o, std::cref(road));
  trailer.advanceTo(4.0);
  double sum = 0, sum2 = 0;
  int n = 0;
  for (double t = 4.0; t < 20.0; t += 0.005, ++n) {
    trailer.advanceTo(t);
    const double a = trailer.specificForce().z();
    sum += a, sum2 += a * a;
  }
  return std::sqrt(sum2 / n - (sum / n) * (sum / n));
}

TEST(RoadTrailer, RougherRoadsShakeTheBodyMore) {
  const double a = verticalAccelerationStd("A"), c = verticalAccelerationStd("C"), e = verticalAccelerationStd("E");
  std::printf("vertical specific force std at 1 m/s: class A %.4f, C %.4f, E %.4f m/s^2\n", a, c, e);
  // ISO 8608: each class quadruples the PSD, doubling the profile's amplitude.
  EXPECT_GT(c, 2.0 * a);
  EXPECT_GT(e, 2.0 * c);
  EXPECT_GT(a, 0.0);
}

TEST(RoadTrailer, CompliantMountsShakeTheCamerasAtTheirOwnFrequency) {
  const SampledRoadSurface road = gridRoad("C", 40.0, 9);
  RoadTrailerOptions o;
  o.speed_mps = 1.0;
  const std::vector<Eigen::Isometry3d> cams = {Eigen::Translation3d(0.8, 0.9, 0.75) * Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitX())};
  RoadTrailer rigid(o, std::cref(road), cams);
  o.mount.compliant = true;
  RoadTrailer compliant(o, std::cref(road), cams);
  rigid.advanceTo(4.0);
  compliant.advanceTo(4.0);
  // The camera's tilt about its image y axis (pitch) over 10.24 s at 1 kHz.
  const int n = 10240;
  cv::Mat pitch(1, n, CV_64F);
  double sum2 = 0;
  for (int i = 0; i < n; ++i) {
    const double t = 4.0 + i * 0.001;
    rigid.advanceTo(t);
    compliant.advanceTo(t);
    EXPECT_TRUE(rigid.mountDeflection(0).isApprox(Eigen::Isometry3d::Identity()));
    const Eigen::Matrix3d R = compliant.mountDeflection(0).linear();
    pitch.at<double>(i) = std::atan2(R(0, 2), R(2, 2));
    sum2 += pitch.at<double>(i) * pitch.at<double>(i);
  }
  const double rms = std::sqrt(sum2 / n);
  // Its spectrum peaks at the mount's mode (above the body's own few hertz).
  cv::Mat spectrum;
  cv::dft(pitch, spectrum, cv::DFT_COMPLEX_OUTPUT);
  double best = 0, peak_hz = 0;
  for (int k = 1; k < n / 2; ++k) {
    const double hz = k / (n * 0.001);
    const cv::Vec2d c = spectrum.at<cv::Vec2d>(k);
    const double power = c[0] * c[0] + c[1] * c[1];
    if (hz > 8.0 && power > best) best = power, peak_hz = hz;
  }
  std::printf("compliant mount (25 Hz, zeta 0.05) on class C at 1 m/s: pitch rms %.1f urad, spectrum peak %.1f Hz\n",
              rms * 1e6, peak_hz);
  EXPECT_GT(rms, 1e-6);   // shaken ...
  EXPECT_LT(rms, 5e-3);   // ... not flung about
  EXPECT_NEAR(peak_hz, o.mount.frequency_hz, 0.1 * o.mount.frequency_hz);  // ringing at its mode
  // The body's motion is the same but for the mounts' reaction: the two bodies stay close.
  EXPECT_LT((rigid.T_world_cart().translation() - compliant.T_world_cart().translation()).norm(), 0.01);
}

TEST(RoadTrailer, BadParametersAreErrors) {
  const auto flat = [](double, double) { return 0.0; };
  RoadTrailerOptions o;
  o.spring_n_per_m = -1;
  EXPECT_THROW(RoadTrailer(o, flat), std::invalid_argument);
  o = RoadTrailerOptions{};
  o.tyre_timeconst_s = 0.001;  // below two steps: MuJoCo would silently stiffen it
  EXPECT_THROW(RoadTrailer(o, flat), std::invalid_argument);
  o = RoadTrailerOptions{};
  o.hfield_length_m = 3.0;  // does not reach the tow's tyres
  EXPECT_THROW(RoadTrailer(o, flat), std::invalid_argument);
  o = RoadTrailerOptions{};
  o.speed_profile = SpeedKnots{{0, 0.2}, {-1, 0.3}};
  EXPECT_THROW(RoadTrailer(o, flat), std::invalid_argument);
  // A road that rises more than the height field's range within its window.
  o = RoadTrailerOptions{};
  EXPECT_THROW(RoadTrailer(o, [](double x, double) { return 0.5 * x; }), std::runtime_error);
  // A model that diverges (an explicit step on a stiff spring) is an error, not a silent
  // reset to its start.
  MujocoModel stiff(R"(<mujoco><option integrator="Euler" timestep="0.01"/><worldbody><body>
      <joint type="slide" stiffness="1e9"/><geom type="sphere" size="0.1" mass="1"/></body></worldbody></mujoco>)",
                    "stiff.xml");
  stiff.data()->qpos[0] = 0.1;
  EXPECT_THROW(
      {
        for (int i = 0; i < 10000; ++i) {
          mj_step(stiff.model(), stiff.data());
          checkMujocoState(stiff.model(), stiff.data());
        }
      },
      std::runtime_error);
  // MuJoCo's own message comes through for a model it rejects.
  try {
    MujocoModel bad("<mujoco><worldbody><geom type=\"sphere\"/></worldbody></mujoco>", "bad.xml");
    FAIL() << "loaded";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("MuJoCo: "), std::string::npos);
    EXPECT_NE(std::string(e.what()).find("size"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace scanbench
