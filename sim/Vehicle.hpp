#pragma once
/// What the simulator needs of a vehicle carrying the cameras (the rail cart, the road
/// trailer), and the speed profile both are driven by.
#include <Eigen/Geometry>
#include <array>
#include <memory>
#include <string>
#include <vector>

#include "sim/MujocoModel.hpp"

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

/// The cameras' mounts. Rigid, or compliant: each camera a body of its own on three sprung,
/// damped hinges about its optical centre, tuned to `frequency_hz` (a bracket's first mode),
/// shaken by what the vehicle goes through and shaking it back.
struct MountOptions {
  bool compliant = false;
  double frequency_hz = 25.0;
  double damping_ratio = 0.05;
  double camera_mass_kg = 1.4;      ///< a Kinect v2
  bool IsValid(std::string* error) const;
};

/// The MJCF bodies of compliant mounts inside a vehicle's body: camera c's body at
/// `T_body_cam[c]` with hinges mount<c>_x, _y, _z (stiffness set once loaded).
std::string compliantMountsXml(const MountOptions& options, const std::vector<Eigen::Isometry3d>& T_body_cam);

/// A vehicle in MuJoCo with the cameras on its body ("cart frame": x forward, y left, z up).
class Vehicle {
 public:
  virtual ~Vehicle() = default;
  /// Steps the simulation until its time reaches t (it may pass t by less than a step; never
  /// backwards). Throws std::runtime_error when the simulation diverges.
  void advanceTo(double t);
  /// The time the pose and readings below belong to. MuJoCo's mj_step leaves the poses and
  /// sensors of the state it integrated from (NOTES): they are read from there, a step behind
  /// the integrator, so that no extra forward pass is spent on a reading.
  double time() const;
  /// Pose of the cart frame in the world, consistent with the current state.
  virtual Eigen::Isometry3d T_world_cart() const = 0;
  /// Pose of the cart frame at time t between the last two steps (interpolated: linear in
  /// position, slerp in rotation), so that instants off the step grid get their own pose; the
  /// current pose outside them.
  Eigen::Isometry3d T_world_cart_at(double t) const;
  /// The IMU's true readings in cart axes: angular velocity (rad/s) and specific force (m/s^2).
  Eigen::Vector3d gyro() const;
  Eigen::Vector3d specificForce() const;
  /// Height of the IMU above the cart origin.
  virtual double imuHeight() const = 0;
  /// Rotation of the encoder wheel on side 0 (left) or 1 (right) about its axle (rad), and its
  /// true radius.
  virtual double encoderWheelAngle(int side) const = 0;
  virtual double wheelRadius() const = 0;
  /// Forward speed of the body (m/s).
  double forwardSpeed() const;
  /// How far camera c's compliant mount has turned it from its rest pose, in the camera's
  /// frame (identity on rigid mounts).
  Eigen::Isometry3d mountDeflection(int camera) const;

 protected:
  /// Loads the model from MJCF text and finds the sensors every vehicle's model has: "gyro"
  /// and "accelerometer" at its IMU site, "velocity" (a velocimeter at the cart frame's
  /// origin); throws with MuJoCo's message, or naming a sensor that is absent.
  void load(const std::string& xml, const std::string& name);
  /// Called before every step, at the integrator's time (data_->time): the vehicle sets its
  /// controls and moves what it keeps around it.
  virtual void beforeStep() = 0;
  /// Finds the compliant mounts' bodies and tunes their hinges to the wanted frequency and
  /// damping from the loaded model's inertia (call once loaded, at rest; `body`: the one the
  /// mounts are on).
  void setUpMounts(const MountOptions& options, int cameras, int body);
  /// A body's pose in the state MuJoCo left (xpos, xquat).
  Eigen::Isometry3d bodyPose(int body) const;
  /// The pose before the last step and its time (set by advanceTo).
  Eigen::Isometry3d previous_T_ = Eigen::Isometry3d::Identity();
  double previous_t_ = -1.0;
  std::unique_ptr<MujocoModel> mujoco_;
  mjModel_* model_ = nullptr;
  mjData_* data_ = nullptr;

 private:
  bool stepped_ = false;
  int gyro_adr_ = 0, accel_adr_ = 0, velocity_adr_ = 0;
  int mount_parent_ = -1;
  std::vector<int> mount_body_;
  std::vector<Eigen::Isometry3d> T_parent_mount_;  ///< rest poses
};

}  // namespace scanbench
