#pragma once
/// The road rig's vehicle (thesis sec. 6.1.1): an enclosure on one axle, hitched behind a
/// towing vehicle, simulated in MuJoCo 2.2. Its wheels hang on sprung, damped slide joints and
/// roll on a height field sampled from the road world's surface; the tow vehicle drives the
/// hitch along the speed profile, riding the same road on its own two axles.
#include <Eigen/Geometry>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "sim/MujocoModel.hpp"
#include "sim/Vehicle.hpp"

namespace scanbench {

struct RoadTrailerOptions {
  double speed_mps = 0.4;            ///< cruise speed of the tow vehicle
  double ramp_s = 2.0;               ///< time to reach it from rest
  SpeedKnots speed_profile;  ///< knots (t_s, speed_mps) in place of the cruise
  MountOptions mount;                ///< the cameras' mounts: rigid or compliant
  double start_x_m = 1.0;            ///< axle centre along the road at t = 0
  double lateral_y_m = 0.0;          ///< the tow's path across the lane (0: lane centre)
  double track_m = 1.8;              ///< wheel spacing: on the road's wheel paths
  double wheel_radius_m = 0.2;
  double wheel_mass_kg = 4.0;        ///< each wheel and hub (unsprung)
  double body_mass_kg = 60.0;        ///< enclosure, cameras, computer, batteries (sprung)
  double com_ahead_m = 0.15;         ///< the sprung mass's centre ahead of the axle
  double hitch_length_m = 1.6;       ///< axle to hitch ball
  double hitch_height_m = 0.45;      ///< hitch ball above the road
  /// Per wheel. 8 kN/m under about 28 kg a wheel: 2.7 Hz body bounce, 35 mm static sag.
  double spring_n_per_m = 8000.0;
  double damper_ns_per_m = 300.0;    ///< damping ratio about 0.3
  /// Tyre contact (MuJoCo solref): time constant and damping ratio; 15 ms is about a 10 Hz
  /// wheel hop, the tyre's own damping is light.
  double tyre_timeconst_s = 0.015;
  double tyre_dampratio = 0.3;
  double tyre_friction = 0.9;
  double tow_overhang_m = 0.9;       ///< hitch to the tow vehicle's rear axle
  double tow_wheelbase_m = 2.5;
  double timestep_s = 0.001;
  /// The height field: a window of the road around the trailer, refilled as it goes.
  double hfield_cell_m = 0.02;
  double hfield_length_m = 10.0;
  double hfield_width_m = 2.6;
  double hfield_range_m = 1.0;       ///< elevation span one window may hold
  bool IsValid(std::string* error) const;
  SpeedProfile profile() const;
  /// How far ahead of the axle the height field reaches (the road it samples must be there).
  double heightFieldAhead_m() const;
};

/// Road surface height z at (x, y), world coordinates; called for every cell of a window.
using RoadHeight = std::function<double(double x, double y)>;

/// The cart frame: origin on the road under the axle centre at static equilibrium on a level
/// road; x forward (towards the hitch), y left, z up.
class RoadTrailer : public Vehicle {
 public:
  /// Builds and loads the model; throws std::invalid_argument on bad options and
  /// std::runtime_error with MuJoCo's message when the model does not load.
  RoadTrailer(const RoadTrailerOptions& options, RoadHeight height, const std::vector<Eigen::Isometry3d>& T_cart_cam = {});
  ~RoadTrailer() override;

  Eigen::Isometry3d T_world_cart() const override;
  double imuHeight() const override { return kImuHeight_m; }
  double encoderWheelAngle(int side) const override;
  double wheelRadius() const override { return options_.wheel_radius_m; }
  /// Compression of a wheel's spring from its static position (m; side 0 left, 1 right).
  double suspensionTravel(int side) const;
  /// Where the tow vehicle holds the hitch ball now (world).
  Eigen::Vector3d hitch() const;
  /// Height-field windows filled so far (one at start, then one every few metres).
  int windowsFilled() const { return windows_filled_; }
  const std::string& xml() const { return xml_; }

  static constexpr double kImuHeight_m = 0.5;

 private:
  void fillWindow(double axle_x);
  double windowHeight(double x, double y) const;  ///< bilinear in the window's grid
  double towHeight(double axle_x) const;           ///< the tow vehicle's rear and front axles
  void placeHitch(double t);
  /// The height field refilled when the trailer nears its ends, the hitch placed.
  void beforeStep() override;

  RoadTrailerOptions options_;
  SpeedProfile profile_;
  RoadHeight height_;
  std::string xml_;
  int body_ = -1, ground_mocap_ = -1, tow_mocap_ = -1, hfield_ = -1;
  int spring_qpos_[2] = {0, 0};
  int encoder_adr_[2] = {0, 0}, spring_adr_[2] = {0, 0};
  int ncol_ = 0, nrow_ = 0;
  double window_x0_ = 0, window_y0_ = 0, window_base_ = 0;
  std::vector<double> window_z_;  ///< nrow x ncol, world heights
  double hitch_x0_ = 0;
  int windows_filled_ = 0;
};

/// The MJCF of the trailer (the height field's data is written after loading).
std::string roadTrailerXml(const RoadTrailerOptions& options, double start_z_m,
                           const std::vector<Eigen::Isometry3d>& T_cart_cam = {});

}  // namespace scanbench
