#pragma once
/// What the simulator needs of a vehicle carrying the cameras (the rail cart, the road
/// trailer), and the speed profile both are driven by.
#include <Eigen/Geometry>
#include <array>
#include <string>
#include <vector>

namespace scanbench {

/// Knots (t_s, speed_mps) of a speed profile.
using SpeedKnots = std::vector<std::array<double, 2>>;

/// Speed against time, piecewise linear through knots (t_s, speed_mps) starting at t = 0 and
/// constant after the last: cruise, accelerate, brake, stop and go on. The default is a ramp
/// from rest to a cruise speed.
class SpeedProfile {
 public:
  SpeedProfile() = default;
  /// From rest to `speed_mps` over `ramp_s`, then constant.
  static SpeedProfile cruise(double speed_mps, double ramp_s);
  /// Throws std::invalid_argument unless the first knot is at t = 0, times increase, speeds
  /// are in [0, 20] m/s and the profile ends moving or stops for good.
  explicit SpeedProfile(SpeedKnots knots);
  double speedAt(double t) const;
  /// Distance covered from t = 0 (exact integral of the profile).
  double distanceAt(double t) const;
  /// The first time the distance reaches `d`; +infinity if it never does.
  double timeAtDistance(double d) const;
  double maxSpeed() const;
  /// The time after which the vehicle stands still for good (the last knot of a profile ending
  /// at 0 m/s); +infinity if it ends moving.
  double stopTime() const;
  const SpeedKnots& knots() const { return knots_; }

 private:
  SpeedKnots knots_ = {{0.0, 0.0}, {1.0, 0.1}};
};

/// A vehicle in MuJoCo with the cameras on its body ("cart frame": x forward, y left, z up).
class Vehicle {
 public:
  virtual ~Vehicle() = default;
  /// Steps the simulation until its time reaches t (it may pass t by less than a step; never
  /// backwards).
  virtual void advanceTo(double t) = 0;
  /// The time the pose and readings below belong to. MuJoCo's mj_step leaves the poses and
  /// sensors of the state it integrated from (NOTES): they are read from there, a step behind
  /// the integrator, so that no extra forward pass is spent on a reading.
  virtual double time() const = 0;
  /// Pose of the cart frame in the world, consistent with the current state.
  virtual Eigen::Isometry3d T_world_cart() const = 0;
  /// Pose of the cart frame at time t between the last two steps (interpolated: linear in
  /// position, slerp in rotation), so that instants off the step grid get their own pose; the
  /// current pose outside them.
  Eigen::Isometry3d T_world_cart_at(double t) const;
  /// The IMU's true readings in cart axes: angular velocity (rad/s) and specific force (m/s^2).
  virtual Eigen::Vector3d gyro() const = 0;
  virtual Eigen::Vector3d specificForce() const = 0;
  /// Height of the IMU above the cart origin.
  virtual double imuHeight() const = 0;
  /// Rotation of the encoder wheel on side 0 (left) or 1 (right) about its axle (rad), and its
  /// true radius.
  virtual double encoderWheelAngle(int side) const = 0;
  virtual double wheelRadius() const = 0;
  /// Forward speed of the body (m/s).
  virtual double forwardSpeed() const = 0;

 protected:
  /// The pose before the last step and its time (set by advanceTo).
  Eigen::Isometry3d previous_T_ = Eigen::Isometry3d::Identity();
  double previous_t_ = -1.0;
};

}  // namespace scanbench
