#include "sim/RoadTrailer.hpp"

#include <mujoco/mujoco.h>

#include <algorithm>
#include <cmath>
#include <sstream>
#include <stdexcept>

namespace scanbench {

namespace {

constexpr double kBehind_m = 1.0;  // height field kept behind the axle

/// Height field kept ahead of the axle: to the tow vehicle's front tyres.
double aheadNeeded(const RoadTrailerOptions& o) {
  return o.hitch_length_m + o.tow_overhang_m + o.tow_wheelbase_m + 0.3;
}

int cells(double length, double cell) { return static_cast<int>(std::lround(length / cell)); }

}  // namespace

bool RoadTrailerOptions::IsValid(std::string* error) const {
  auto fail = [&](const std::string& e) {
    if (error) *error = e;
    return false;
  };
  if (!(speed_mps > 0 && speed_mps <= 20)) return fail("speed_mps must be in (0, 20]");
  if (ramp_s < 0) return fail("ramp_s must be >= 0");
  if (!speed_profile.empty()) try {
      SpeedProfile check(speed_profile);
    } catch (const std::invalid_argument& e) {
      return fail(e.what());
    }
  if (!(wheel_radius_m >= 0.05 && wheel_radius_m <= 0.6)) return fail("wheel_radius_m must be in [0.05, 0.6]");
  if (!(track_m >= 0.5 && track_m <= 3.0)) return fail("track_m must be in [0.5, 3]");
  if (!(body_mass_kg > 0 && wheel_mass_kg > 0)) return fail("body_mass_kg and wheel_mass_kg must be > 0");
  if (!(hitch_length_m >= 0.5 && hitch_length_m <= 5 && std::abs(com_ahead_m) < hitch_length_m))
    return fail("hitch_length_m must be in [0.5, 5] and |com_ahead_m| below it");
  if (!(hitch_height_m > 0.1 && hitch_height_m < 1.5)) return fail("hitch_height_m must be in (0.1, 1.5)");
  if (!(spring_n_per_m > 0 && damper_ns_per_m >= 0)) return fail("spring_n_per_m must be > 0, damper_ns_per_m >= 0");
  if (!(timestep_s > 0 && timestep_s <= 0.005)) return fail("timestep_s must be in (0, 0.005]");
  // MuJoCo needs a contact time constant of at least two steps.
  if (!(tyre_timeconst_s >= 2 * timestep_s && tyre_dampratio > 0)) return fail("tyre_timeconst_s must be >= 2 timesteps, tyre_dampratio > 0");
  if (!(tyre_friction > 0)) return fail("tyre_friction must be > 0");
  if (!(tow_overhang_m >= 0 && tow_wheelbase_m > 0.5)) return fail("tow_overhang_m >= 0, tow_wheelbase_m > 0.5");
  if (!(hfield_cell_m >= 0.005 && hfield_cell_m <= 0.2)) return fail("hfield_cell_m must be in [0.005, 0.2]");
  if (!(hfield_length_m >= kBehind_m + aheadNeeded(*this) + 1.0))
    return fail("hfield_length_m must reach from 1 m behind the axle to the tow's front tyres plus 1 m (" +
                std::to_string(kBehind_m + aheadNeeded(*this) + 1.0) + " m)");
  if (!(hfield_width_m >= track_m + 2 * wheel_radius_m)) return fail("hfield_width_m must cover both wheels");
  if (!(hfield_range_m > 0)) return fail("hfield_range_m must be > 0");
  if (std::string e; !mount.IsValid(&e)) return fail(e);
  return true;
}

double RoadTrailerOptions::heightFieldAhead_m() const { return hfield_length_m - kBehind_m; }

SpeedProfile RoadTrailerOptions::profile() const {
  return speed_profile.empty() ? SpeedProfile::cruise(speed_mps, ramp_s) : SpeedProfile(speed_profile);
}

namespace {

/// The sprung mass: the enclosure box and a light tongue, their centre `com_ahead_m` ahead.
struct SprungMass {
  double enclosure_kg, enclosure_x, tongue_kg, tongue_x;
};
SprungMass sprungMass(const RoadTrailerOptions& o) {
  SprungMass s;
  s.tongue_kg = 0.03 * o.body_mass_kg;
  s.tongue_x = 0.5 * (0.6 + o.hitch_length_m);
  s.enclosure_kg = o.body_mass_kg - s.tongue_kg;
  s.enclosure_x = (o.com_ahead_m * o.body_mass_kg - s.tongue_kg * s.tongue_x) / s.enclosure_kg;
  return s;
}

}  // namespace

std::string roadTrailerXml(const RoadTrailerOptions& o, double start_z_m, const std::vector<Eigen::Isometry3d>& T_cart_cam) {
  std::ostringstream x;
  x.precision(9);
  const double R = o.wheel_radius_m;
  const int ncol = cells(o.hfield_length_m, o.hfield_cell_m) + 1, nrow = cells(o.hfield_width_m, o.hfield_cell_m) + 1;
  const double hx = (ncol - 1) * o.hfield_cell_m / 2, hy = (nrow - 1) * o.hfield_cell_m / 2;
  const SprungMass s = sprungMass(o);
  // At static equilibrium on a level road each spring carries its share of the sprung weight
  // (the hitch carries the rest): preloaded so that the wheels then sit at zero travel.
  const double axle_share = 1.0 - o.com_ahead_m / o.hitch_length_m;
  const double preload = o.body_mass_kg * 9.81 * axle_share / 2;
  const double hitch_z = o.hitch_height_m - R;  // in the body frame (origin at the axle centre)
  x << "<mujoco model=\"road_trailer\">\n"
    << "  <option timestep=\"" << o.timestep_s << "\" integrator=\"implicit\" gravity=\"0 0 -9.81\"/>\n"
    << "  <asset><hfield name=\"road\" nrow=\"" << nrow << "\" ncol=\"" << ncol << "\" size=\"" << hx << " " << hy
    << " " << o.hfield_range_m << " 0.1\"/></asset>\n"
    << "  <worldbody>\n"
    << "    <body name=\"ground\" mocap=\"true\" pos=\"" << o.start_x_m << " " << o.lateral_y_m << " "
    << start_z_m - 0.5 << "\"><geom name=\"road\" type=\"hfield\" hfield=\"road\" friction=\"" << o.tyre_friction
    << " 0.005 0.0001\"/></body>\n"
    << "    <body name=\"tow\" mocap=\"true\" pos=\"" << o.start_x_m + o.hitch_length_m << " " << o.lateral_y_m << " "
    << start_z_m + R + hitch_z << "\"/>\n"
    << "    <body name=\"trailer\" pos=\"" << o.start_x_m << " " << o.lateral_y_m << " " << start_z_m + R << "\">\n"
    << "      <freejoint name=\"trailer_free\"/>\n"
    << "      <geom name=\"enclosure\" type=\"box\" pos=\"" << s.enclosure_x << " 0 " << 0.55 - R << "\" size=\"0.6 "
    << o.track_m / 2 + 0.2 << " 0.45\" mass=\"" << s.enclosure_kg << "\" contype=\"0\" conaffinity=\"0\"/>\n"
    << "      <geom name=\"tongue\" type=\"capsule\" fromto=\"0.6 0 " << hitch_z << " " << o.hitch_length_m << " 0 "
    << hitch_z << "\" size=\"0.03\" mass=\"" << s.tongue_kg << "\" contype=\"0\" conaffinity=\"0\"/>\n"
    << "      <site name=\"imu\" pos=\"0 0 " << RoadTrailer::kImuHeight_m - R << "\"/>\n"
    << "      <site name=\"origin\" pos=\"0 0 " << -R << "\"/>\n";
  const char* sides[2] = {"l", "r"};
  for (int k = 0; k < 2; ++k) {
    const double y = k == 0 ? o.track_m / 2 : -o.track_m / 2;
    x << "      <body name=\"hub_" << sides[k] << "\" pos=\"0 " << y << " 0\">\n"
      << "        <joint name=\"spring_" << sides[k] << "\" type=\"slide\" axis=\"0 0 1\" stiffness=\""
      << o.spring_n_per_m << "\" damping=\"" << o.damper_ns_per_m << "\" springref=\"" << -preload / o.spring_n_per_m
      << "\" limited=\"true\" range=\"-0.1 0.1\"/>\n"
      << "        <geom type=\"sphere\" size=\"0.04\" mass=\"" << 0.4 * o.wheel_mass_kg
      << "\" contype=\"0\" conaffinity=\"0\"/>\n"
      << "        <body name=\"wheel_" << sides[k] << "\">\n"
      << "          <joint name=\"axle_" << sides[k] << "\" type=\"hinge\" axis=\"0 1 0\" damping=\"0.002\"/>\n"
      << "          <geom name=\"tyre_" << sides[k] << "\" type=\"cylinder\" zaxis=\"0 1 0\" size=\"" << R << " 0.03\" mass=\""
      << 0.6 * o.wheel_mass_kg << "\" solref=\"" << o.tyre_timeconst_s << " " << o.tyre_dampratio << "\" friction=\""
      << o.tyre_friction << " 0.005 0.0001\"/>\n"
      << "        </body>\n"
      << "      </body>\n";
  }
  // The body frame sits at the axle, R above the cart frame.
  std::vector<Eigen::Isometry3d> T_body_cam;
  for (const auto& T : T_cart_cam) T_body_cam.push_back(Eigen::Translation3d(0, 0, -R) * T);
  x << compliantMountsXml(o.mount, T_body_cam);
  x << "    </body>\n  </worldbody>\n"
    << "  <equality><connect name=\"hitch\" body1=\"trailer\" body2=\"tow\" anchor=\"" << o.hitch_length_m << " 0 "
    << hitch_z << "\" solref=\"0.005 1\"/></equality>\n"
    << "  <sensor>\n"
    << "    <gyro name=\"gyro\" site=\"imu\"/>\n"
    << "    <accelerometer name=\"accelerometer\" site=\"imu\"/>\n"
    << "    <velocimeter name=\"velocity\" site=\"origin\"/>\n";
  for (int k = 0; k < 2; ++k)
    x << "    <jointpos name=\"encoder_" << sides[k] << "\" joint=\"axle_" << sides[k] << "\"/>\n"
      << "    <jointpos name=\"travel_" << sides[k] << "\" joint=\"spring_" << sides[k] << "\"/>\n";
  x << "  </sensor>\n</mujoco>\n";
  return x.str();
}

RoadTrailer::RoadTrailer(const RoadTrailerOptions& options, RoadHeight height,
                         const std::vector<Eigen::Isometry3d>& T_cart_cam)
    : options_(options), height_(std::move(height)) {
  std::string error;
  if (!options_.IsValid(&error)) throw std::invalid_argument("vehicle: " + error);
  if (!height_) throw std::invalid_argument("vehicle: the trailer needs the road's height");
  profile_ = options_.profile();
  const RoadTrailerOptions& o = options_;
  const double R = o.wheel_radius_m, half = o.track_m / 2, a = o.hitch_height_m - R, L = o.hitch_length_m;
  ncol_ = cells(o.hfield_length_m, o.hfield_cell_m) + 1;
  nrow_ = cells(o.hfield_width_m, o.hfield_cell_m) + 1;
  // The road under the wheels at the start, then the body's pitch that puts the hitch ball
  // where the tow vehicle holds it (solved by Newton on -L sin p + a cos p = dz).
  const double z_wheels = 0.5 * (height_(o.start_x_m, o.lateral_y_m + half) + height_(o.start_x_m, o.lateral_y_m - half));
  xml_ = roadTrailerXml(o, z_wheels, T_cart_cam);
  load(xml_, "road_trailer.xml");
  body_ = mujoco_->id(mjOBJ_BODY, "trailer");
  ground_mocap_ = model_->body_mocapid[mujoco_->id(mjOBJ_BODY, "ground")];
  tow_mocap_ = model_->body_mocapid[mujoco_->id(mjOBJ_BODY, "tow")];
  hfield_ = mujoco_->id(mjOBJ_HFIELD, "road");
  const char* springs[2] = {"spring_l", "spring_r"};
  const char* encoders[2] = {"encoder_l", "encoder_r"};
  const char* travels[2] = {"travel_l", "travel_r"};
  for (int k = 0; k < 2; ++k) {
    spring_qpos_[k] = model_->jnt_qposadr[mujoco_->id(mjOBJ_JOINT, springs[k])];
    encoder_adr_[k] = model_->sensor_adr[mujoco_->id(mjOBJ_SENSOR, encoders[k])];
    spring_adr_[k] = model_->sensor_adr[mujoco_->id(mjOBJ_SENSOR, travels[k])];
  }
  fillWindow(o.start_x_m);
  const double z_axle = z_wheels + R;
  double pitch = 0, hitch_x = o.start_x_m + L, hitch_z = 0;
  for (int it = 0; it < 3; ++it) {
    hitch_z = towHeight(hitch_x);
    const double dz = hitch_z - z_axle;
    for (int n = 0; n < 6; ++n) {
      const double f = -L * std::sin(pitch) + a * std::cos(pitch) - dz;
      const double df = -L * std::cos(pitch) - a * std::sin(pitch);
      pitch -= f / df;
    }
    hitch_x = o.start_x_m + L * std::cos(pitch) + a * std::sin(pitch);
  }
  hitch_x0_ = hitch_x;
  // The free joint's pose: qpos [x y z qw qx qy qz]; pitch about y.
  data_->qpos[0] = o.start_x_m;
  data_->qpos[1] = o.lateral_y_m;
  data_->qpos[2] = z_axle;
  data_->qpos[3] = std::cos(pitch / 2);
  data_->qpos[4] = 0;
  data_->qpos[5] = std::sin(pitch / 2);
  data_->qpos[6] = 0;
  // Each wheel starts on the road under it.
  for (int k = 0; k < 2; ++k)
    data_->qpos[spring_qpos_[k]] = height_(o.start_x_m, o.lateral_y_m + (k == 0 ? half : -half)) - z_wheels;
  placeHitch(0.0);
  setUpMounts(o.mount, static_cast<int>(T_cart_cam.size()), body_);
  mj_forward(model_, data_);
}

RoadTrailer::~RoadTrailer() = default;


void RoadTrailer::fillWindow(double axle_x) {
  const RoadTrailerOptions& o = options_;
  const double cell = o.hfield_cell_m;
  window_x0_ = std::floor((axle_x - kBehind_m) / cell) * cell;
  window_y0_ = std::floor((o.lateral_y_m - o.hfield_width_m / 2) / cell) * cell;
  window_z_.resize(std::size_t(nrow_) * ncol_);
  double lo = 1e300, hi = -1e300;
  for (int r = 0; r < nrow_; ++r)
    for (int c = 0; c < ncol_; ++c) {
      const double z = height_(window_x0_ + c * cell, window_y0_ + r * cell);
      window_z_[std::size_t(r) * ncol_ + c] = z;
      lo = std::min(lo, z), hi = std::max(hi, z);
    }
  window_base_ = lo - 0.01;
  if (hi - window_base_ > o.hfield_range_m)
    throw std::runtime_error("vehicle: the road rises " + std::to_string(hi - lo) + " m within the height field's " +
                             std::to_string(o.hfield_length_m) + " m window at x = " + std::to_string(window_x0_) +
                             " m, more than hfield_range_m");
  // MuJoCo's height field: row r at y = -size_y + r dy, column c at x = -size_x + c dx, each
  // sample's elevation data x size_z above the geom (here the mocap body's origin).
  float* data = model_->hfield_data + model_->hfield_adr[hfield_];
  for (std::size_t i = 0; i < window_z_.size(); ++i) data[i] = float((window_z_[i] - window_base_) / o.hfield_range_m);
  mjtNum* p = data_->mocap_pos + 3 * ground_mocap_;
  p[0] = window_x0_ + (ncol_ - 1) * cell / 2;
  p[1] = window_y0_ + (nrow_ - 1) * cell / 2;
  p[2] = window_base_;
  ++windows_filled_;
}

double RoadTrailer::windowHeight(double x, double y) const {
  const double cell = options_.hfield_cell_m;
  const double u = std::clamp((x - window_x0_) / cell, 0.0, ncol_ - 1.000001);
  const double v = std::clamp((y - window_y0_) / cell, 0.0, nrow_ - 1.000001);
  const int c = int(u), r = int(v);
  const double fu = u - c, fv = v - r;
  const auto z = [&](int rr, int cc) { return window_z_[std::size_t(rr) * ncol_ + cc]; };
  return (1 - fv) * ((1 - fu) * z(r, c) + fu * z(r, c + 1)) + fv * ((1 - fu) * z(r + 1, c) + fu * z(r + 1, c + 1));
}

double RoadTrailer::towHeight(double hitch_x) const {
  const RoadTrailerOptions& o = options_;
  // Each tow axle rides the mean of its two tyres, each over a 0.2 m contact envelope.
  const auto axle = [&](double x) {
    double sum = 0;
    for (double side : {-1.0, 1.0})
      for (int i = -2; i <= 2; ++i) sum += windowHeight(x + 0.05 * i, o.lateral_y_m + side * o.track_m / 2);
    return sum / 10;
  };
  const double rear = axle(hitch_x + o.tow_overhang_m), front = axle(hitch_x + o.tow_overhang_m + o.tow_wheelbase_m);
  return o.hitch_height_m + rear + (rear - front) * o.tow_overhang_m / o.tow_wheelbase_m;
}

void RoadTrailer::placeHitch(double t) {
  const double x = hitch_x0_ + profile_.distanceAt(t);
  mjtNum* p = data_->mocap_pos + 3 * tow_mocap_;
  p[0] = x;
  p[1] = options_.lateral_y_m;
  p[2] = towHeight(x);
}

void RoadTrailer::beforeStep() {
  const double axle_x = data_->qpos[0];
  if (axle_x - window_x0_ < kBehind_m ||
      window_x0_ + (ncol_ - 1) * options_.hfield_cell_m - axle_x < aheadNeeded(options_))
    fillWindow(axle_x);
  // The hitch where the tow vehicle holds it at the integrator's time: the step's constraint
  // and the sensors it leaves behind agree (a hitch one step ahead read as a steady pull of
  // 15 m/s^2 in the accelerometer).
  placeHitch(data_->time);
}

Eigen::Isometry3d RoadTrailer::T_world_cart() const {
  Eigen::Isometry3d T = bodyPose(body_);
  T.translation() -= options_.wheel_radius_m * T.linear().col(2);
  return T;
}

double RoadTrailer::encoderWheelAngle(int side) const { return data_->sensordata[encoder_adr_[side]]; }

double RoadTrailer::suspensionTravel(int side) const { return data_->sensordata[spring_adr_[side]]; }

Eigen::Vector3d RoadTrailer::hitch() const {
  const mjtNum* p = data_->mocap_pos + 3 * tow_mocap_;
  return {p[0], p[1], p[2]};
}


}  // namespace scanbench
