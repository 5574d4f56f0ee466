#pragma once
/// A four-wheeled inspection cart on the world's rails, simulated in MuJoCo 2.2: flanged wheels
/// on the railheads, rear axle driven by a velocity servo at the speed setpoint.
#include <Eigen/Geometry>
#include <memory>
#include <algorithm>
#include <string>
#include <vector>

#include "scenes/World.hpp"
#include "sim/MujocoModel.hpp"
#include "sim/Vehicle.hpp"

namespace scanbench {

/// Height of the IMU above the cart origin (inside the enclosure).
constexpr double kImuHeight_m = 0.2;

struct RailCartOptions {
  double speed_mps = 0.1;          ///< cruise speed setpoint
  double ramp_s = 1.0;             ///< time to reach the setpoint from rest
  /// Knots (t_s, speed_mps) of a speed profile in place of the cruise (SpeedProfile).
  SpeedKnots speed_profile;
  MountOptions mount;              ///< the cameras' mounts: rigid or compliant
  double start_x_m = 0.6;          ///< cart origin along the track at t = 0
  double wheel_radius_m = 0.075;
  double wheelbase_m = 0.6;
  double body_mass_kg = 25.0;
  double flange_height_m = 0.04;   ///< flange radius above the tread (NOTES: 4 cm stays on)
  double flange_clearance_m = 0.005;
  /// Flange on gauge face, steel on steel (greased flanges 0.1-0.25). At the treads' 0.8 a
  /// flange in contact on a curve brakes the cart by several per cent.
  double flange_friction = 0.2;
  double servo_gain = 20.0;        ///< velocity servo kv (N m s / rad)
  /// MuJoCo's default step: contacts (4 ms time constant) stay at two steps, and the 100 m
  /// run's 1000 s of motion take half the steps of 1 ms.
  double timestep_s = 0.002;
  /// Wheel-rail contact time constant (MuJoCo solref, critically damped): three steps; at 6 ms
  /// a wheel sinks about 0.3 mm into its rail under the cart's weight.
  double contact_timeconst_s = 0.006;
  bool IsValid(std::string* error) const;
  /// The setpoint over time: `speed_profile`, or the ramp to the cruise speed.
  SpeedProfile profile() const;
};

/// Each wheel runs on its own short box of railhead (a "pad", a MuJoCo mocap body) that the
/// cart keeps under it as it goes: placed at the rail's surface under the wheel and turned to
/// the rail's tangent there, through curves, cant, grade and the joints' dips alike. Collision
/// cost stays that of four boxes whatever the track.
struct RailPad {
  Eigen::Vector3d centre = Eigen::Vector3d::Zero();  ///< box centre (world)
  Eigen::Quaterniond rotation = Eigen::Quaterniond::Identity();  ///< x along the rail, z normal to its top
};
constexpr double kRailPadHalfLength_m = 0.15;
constexpr double kRailPadHalfHeight_m = 0.02;
/// The pad of `rail` (0 left, 1 right) at track station `station`.
RailPad railPad(const RailGeometry& track, int rail, double station);

/// The cart frame: origin on the track centreline at railhead-top height, midway between the
/// axles; x forward, y left, z up.
class RailCart : public Vehicle {
 public:
  /// Builds and loads the model; throws std::runtime_error with MuJoCo's message on failure.
  /// `T_cart_cam`: the cameras' poses (their mounts, when compliant).
  RailCart(const RailGeometry& track, const RailCartOptions& options, const std::vector<Eigen::Isometry3d>& T_cart_cam = {});
  ~RailCart() override;

  Eigen::Isometry3d T_world_cart() const override;
  /// The IMU sits kImuHeight_m above the cart origin.
  double imuHeight() const override { return kImuHeight_m; }
  /// Rotation of a rear wheel about its axle (rad; rail 0 left, 1 right).
  double rearAxleAngle(int rail) const;
  double encoderWheelAngle(int side) const override { return rearAxleAngle(side); }
  double wheelRadius() const override { return options_.wheel_radius_m; }
  /// The MJCF text the model was built from.
  const std::string& xml() const { return xml_; }

 private:
  RailCartOptions options_;
  SpeedProfile profile_;
  std::string xml_;
  int body_ = -1;
  /// The rear axles' setpoint, and the pads moved under the wheels.
  void beforeStep() override;
  // The pads under the wheels (fl, fr, rl, rr), moved when their wheel has moved 1 mm.
  void movePads(bool force);
  RailGeometry track_;
  int tread_geom_[4] = {0, 0, 0, 0};
  int pad_mocap_[4] = {0, 0, 0, 0};
  Eigen::Vector3d pad_at_[4];
  int encoder_adr_[2] = {0, 0};
};

/// The MJCF of a cart on `track` (also used by tests).
std::string railCartXml(const RailGeometry& track, const RailCartOptions& options,
                        const std::vector<Eigen::Isometry3d>& T_cart_cam = {});

}  // namespace scanbench
