#include "sim/RailCart.hpp"

#include <mujoco/mujoco.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <sstream>
#include <stdexcept>

namespace scanbench {

RailChords railChords(const RailGeometry& g, int rail) {
  const TrackAlignment& A = g.alignment;
  const double rail_box_half_h = 0.02;
  double min_radius = 1e9;
  for (const auto& c : A.options().curves) min_radius = std::min(min_radius, std::abs(c.radius_m));
  const double chord = std::clamp(std::sqrt(8 * 1e-4 * min_radius), 0.2, 2.0);
  RailChords chords;
  chords.station0 = -2.0;
  const double s1 = g.length_m + 2.0;
  const int n = static_cast<int>(std::ceil((s1 - chords.station0) / chord));
  chords.step = (s1 - chords.station0) / n;
  for (int k = 0; k < n; ++k) {
    const double a = chords.station0 + chords.step * k, b = a + chords.step;
    const Eigen::Vector3d pa = A.toWorld({a, g.rail_center_y_m[rail], g.rail_top_z_m});
    const Eigen::Vector3d pb = A.toWorld({b, g.rail_center_y_m[rail], g.rail_top_z_m});
    const Eigen::Isometry3d T_mid = A.T_world_track((a + b) / 2);
    const Eigen::Vector3d ex = (pb - pa).normalized();
    const Eigen::Vector3d ez = (T_mid.linear().col(2) - T_mid.linear().col(2).dot(ex) * ex).normalized();
    Eigen::Matrix3d R;
    R << ex, ez.cross(ex), ez;
    chords.rotation.emplace_back(R);
    chords.centre.push_back((pa + pb) / 2 - rail_box_half_h * ez);
    chords.half_length = std::max(chords.half_length, (pb - pa).norm() / 2 + 0.005);
  }
  return chords;
}

int firstChord(const RailChords& chords, double station) {
  const int n = static_cast<int>(chords.centre.size());
  const int k = static_cast<int>(std::floor((station - chords.station0) / chords.step)) - chords.slots() / 2;
  return std::clamp(k, 0, n - chords.slots());
}

bool RailCartOptions::IsValid(std::string* error) const {
  auto fail = [&](const char* e) {
    if (error) *error = e;
    return false;
  };
  if (!(speed_mps > 0 && speed_mps <= 20)) return fail("speed_mps must be in (0, 20]");
  if (!(wheel_radius_m > 0.02 && wheel_radius_m < 0.5)) return fail("wheel_radius_m must be in (0.02, 0.5)");
  if (!(wheelbase_m > 0.1)) return fail("wheelbase_m must be > 0.1");
  if (!(body_mass_kg > 0)) return fail("body_mass_kg must be > 0");
  if (!(flange_height_m > 0 && flange_clearance_m >= 0)) return fail("flange height > 0, clearance >= 0");
  if (!(flange_friction >= 0 && flange_friction <= 1)) return fail("flange_friction must be in [0, 1]");
  if (!(timestep_s > 0 && timestep_s <= 0.01)) return fail("timestep_s must be in (0, 0.01]");
  if (ramp_s < 0) return fail("ramp_s must be >= 0");
  if (!speed_profile.empty()) try {
      SpeedProfile check(speed_profile);
    } catch (const std::invalid_argument& e) {
      if (error) *error = e.what();
      return false;
    }
  return true;
}

SpeedProfile RailCartOptions::profile() const {
  return speed_profile.empty() ? SpeedProfile::cruise(speed_mps, ramp_s) : SpeedProfile(speed_profile);
}

std::string railCartXml(const RailGeometry& g, const RailCartOptions& o) {
  std::ostringstream x;
  x.precision(9);
  const double R = o.wheel_radius_m;
  const double head_half = g.head_width_m / 2, rail_box_half_h = 0.02;
  // MuJoCo takes the larger of two geoms' friction: treads (default 0.8) grip the railhead
  // with 0.8, flanges (flange_friction) rub its gauge face with flange_friction.
  x << "<mujoco model=\"rail_cart\">\n"
    << "  <option timestep=\"" << o.timestep_s << "\" integrator=\"implicit\" gravity=\"0 0 -9.81\"/>\n"
    << "  <default><geom friction=\"0.8 0.005 0.0001\" solref=\"0.004 1\" solimp=\"0.95 0.99 0.001\"/></default>\n"
    << "  <worldbody>\n";
  // Railheads as continuous boxes. Box ends at joint gaps made the convex collider push the
  // wheels backwards and derail them (seen with 6 mm gaps), so joints are not modelled here yet.
  // On a curve or grade each rail is a chain of chords, overlapping by a centimetre so that
  // no box end faces a wheel; chords are short enough that their sagitta stays under 0.1 mm.
  const TrackAlignment& A = g.alignment;
  for (int r = 0; r < 2; ++r) {
    if (A.identity()) {
      x << "    <geom name=\"rail" << r << "\" type=\"box\" pos=\"" << g.length_m / 2 << " "
        << g.rail_center_y_m[r] << " " << g.rail_top_z_m - rail_box_half_h << "\" size=\""
        << g.length_m / 2 + 2.0 << " " << head_half << " " << rail_box_half_h << "\" friction=\""
        << o.flange_friction << " 0.005 0.0001\"/>\n";
      continue;
    }
    // Only a window of chords around the cart exists in the model, as mocap bodies that the
    // cart moves ahead as it goes (RailCart::advanceTo): collision cost stays that of a few
    // boxes whatever the track's length.
    const RailChords chords = railChords(g, r);
    const int first = firstChord(chords, o.start_x_m);
    for (int k = first; k < first + chords.slots(); ++k) {
      const int slot = k % chords.slots();  // chord k always sits in slot k mod slots
      const Eigen::Vector3d& c = chords.centre[k];
      const Eigen::Quaterniond& q = chords.rotation[k];
      x << "    <body name=\"chord" << r << "_" << slot << "\" mocap=\"true\" pos=\"" << c.x() << " " << c.y() << " "
        << c.z() << "\" quat=\"" << q.w() << " " << q.x() << " " << q.y() << " " << q.z() << "\"><geom type=\"box\" size=\""
        << chords.half_length << " " << head_half << " " << rail_box_half_h << "\" friction=\"" << o.flange_friction
        << " 0.005 0.0001\"/></body>\n";
    }
  }
  const Eigen::Isometry3d T_start = A.T_world_track(o.start_x_m);
  const Eigen::Vector3d start = T_start * Eigen::Vector3d(0, 0, g.rail_top_z_m);
  const Eigen::Quaterniond q_start(T_start.linear());
  x << "    <body name=\"cart\" pos=\"" << start.x() << " " << start.y() << " " << start.z()
    << "\" quat=\"" << q_start.w() << " " << q_start.x() << " " << q_start.y() << " " << q_start.z()
    << "\">\n"
    << "      <freejoint name=\"cart_free\"/>\n"
    << "      <geom name=\"enclosure\" type=\"box\" pos=\"0 0 " << R + 0.35 << "\" size=\"0.45 "
    << g.rail_center_y_m[0] + 0.1 << " 0.3\" mass=\"" << o.body_mass_kg
    << "\" contype=\"0\" conaffinity=\"0\"/>\n"
    << "      <site name=\"imu\" pos=\"0 0 " << kImuHeight_m << "\"/>\n";
  const char* names[2][2] = {{"fl", "fr"}, {"rl", "rr"}};
  for (int a = 0; a < 2; ++a) {
    const double ax = a == 0 ? o.wheelbase_m / 2 : -o.wheelbase_m / 2;
    for (int r = 0; r < 2; ++r) {
      const double y = g.rail_center_y_m[r];
      // Flange on the gauge (inner) side of the railhead.
      const double inner = y > 0 ? -1.0 : 1.0;
      const double flange_y = inner * (head_half + o.flange_clearance_m + 0.005);
      x << "      <body name=\"wheel_" << names[a][r] << "\" pos=\"" << ax << " " << y << " " << R
        << "\">\n"
        << "        <joint name=\"axle_" << names[a][r] << "\" type=\"hinge\" axis=\"0 1 0\" damping=\"0.01\"/>\n"
        << "        <geom type=\"cylinder\" size=\"" << R << " 0.03\" zaxis=\"0 1 0\" mass=\"1.5\"/>\n"
        << "        <geom type=\"cylinder\" size=\"" << R + o.flange_height_m
        << " 0.005\" pos=\"0 " << flange_y << " 0\" zaxis=\"0 1 0\" mass=\"0.3\" friction=\"" << o.flange_friction << " 0.005 0.0001\"/>\n"
        << "      </body>\n";
    }
  }
  x << "    </body>\n  </worldbody>\n  <actuator>\n";
  for (int r = 0; r < 2; ++r)
    x << "    <velocity name=\"drive_" << names[1][r] << "\" joint=\"axle_" << names[1][r]
      << "\" kv=\"" << o.servo_gain << "\"/>\n";
  x << "  </actuator>\n  <sensor>\n"
    << "    <gyro name=\"gyro\" site=\"imu\"/>\n"
    << "    <accelerometer name=\"accelerometer\" site=\"imu\"/>\n"
    << "  </sensor>\n</mujoco>\n";
  return x.str();
}

RailCart::RailCart(const RailGeometry& track, const RailCartOptions& options) : options_(options) {
  std::string error;
  if (!options_.IsValid(&error)) throw std::invalid_argument("vehicle: " + error);
  profile_ = options_.profile();
  xml_ = railCartXml(track, options_);
  mujoco_ = std::make_unique<MujocoModel>(xml_, "rail_cart.xml");
  model_ = mujoco_->model();
  data_ = mujoco_->data();
  body_ = mujoco_->id(mjOBJ_BODY, "cart");
  gyro_adr_ = model_->sensor_adr[mujoco_->id(mjOBJ_SENSOR, "gyro")];
  accel_adr_ = model_->sensor_adr[mujoco_->id(mjOBJ_SENSOR, "accelerometer")];
  for (int r = 0; r < 2; ++r)
    rear_axle_qpos_[r] = model_->jnt_qposadr[mujoco_->id(mjOBJ_JOINT, r == 0 ? "axle_rl" : "axle_rr")];
  if (!track.alignment.identity()) {
    // The chord window must reach past the wheels, with the travel between two of its moves.
    const RailChords probe = railChords(track, 0);
    const double reach = (probe.slots() / 2 - 1) * probe.step;
    const double needed = options_.wheelbase_m / 2 + options_.wheel_radius_m + 20 * profile_.maxSpeed() * options_.timestep_s;
    if (probe.slots() == kChordSlots && needed > reach)
      throw std::invalid_argument("vehicle: wheelbase, wheel radius and speed x timestep reach " +
                                  std::to_string(needed) + " m from the cart centre, beyond the rail window's " +
                                  std::to_string(reach) + " m");
    alignment_ = track.alignment;
    for (int r = 0; r < 2; ++r) {
      chords_[r] = railChords(track, r);
      chord_first_[r] = firstChord(chords_[r], options_.start_x_m);
      for (int slot = 0; slot < chords_[r].slots(); ++slot) {
        const std::string name = "chord" + std::to_string(r) + "_" + std::to_string(slot);
        chord_mocap_[r].push_back(model_->body_mocapid[mj_name2id(model_, mjOBJ_BODY, name.c_str())]);
      }
    }
  }
  mj_forward(model_, data_);
}

RailCart::~RailCart() = default;

double RailCart::time() const { return data_->time; }

void RailCart::advanceTo(double t) {
  const double R = options_.wheel_radius_m;
  bool stepped = false;
  while (data_->time < t - 0.5 * model_->opt.timestep) {
    const double setpoint = profile_.speedAt(data_->time) / R;
    for (int i = 0; i < model_->nu; ++i) data_->ctrl[i] = setpoint;
    if (alignment_ && ++steps_since_window_ >= 20) moveChordWindow();
    mj_step(model_, data_);
    stepped = true;
  }
  // After mj_step, poses and sensors belong to the state before integration (NOTES):
  // recompute them (once: an unmoved state stays computed).
  if (stepped) mj_forward(model_, data_);
}

void RailCart::moveChordWindow() {
  steps_since_window_ = 0;
  const mjtNum* p = data_->xpos + 3 * body_;
  const double station = alignment_->station(Eigen::Vector3d(p[0], p[1], p[2]));
  for (int r = 0; r < 2; ++r) {
    const RailChords& chords = chords_[r];
    const int first = firstChord(chords, station);
    if (first == chord_first_[r]) continue;
    // Chords leaving the window hand their slots to those entering (chord k in slot k mod n).
    for (int k = first; k < first + chords.slots(); ++k) {
      if (k >= chord_first_[r] && k < chord_first_[r] + chords.slots()) continue;  // already in place
      const int mocap = chord_mocap_[r][k % chords.slots()];
      for (int i = 0; i < 3; ++i) data_->mocap_pos[3 * mocap + i] = chords.centre[k][i];
      const Eigen::Quaterniond& q = chords.rotation[k];
      data_->mocap_quat[4 * mocap] = q.w();
      data_->mocap_quat[4 * mocap + 1] = q.x();
      data_->mocap_quat[4 * mocap + 2] = q.y();
      data_->mocap_quat[4 * mocap + 3] = q.z();
    }
    chord_first_[r] = first;
  }
}

Eigen::Isometry3d RailCart::T_world_cart() const {
  const mjtNum* p = data_->xpos + 3 * body_;
  const mjtNum* q = data_->xquat + 4 * body_;
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = Eigen::Quaterniond(q[0], q[1], q[2], q[3]).normalized().toRotationMatrix();
  T.translation() = Eigen::Vector3d(p[0], p[1], p[2]);
  return T;
}

Eigen::Vector3d RailCart::gyro() const {
  return {data_->sensordata[gyro_adr_], data_->sensordata[gyro_adr_ + 1], data_->sensordata[gyro_adr_ + 2]};
}

Eigen::Vector3d RailCart::specificForce() const {
  return {data_->sensordata[accel_adr_], data_->sensordata[accel_adr_ + 1], data_->sensordata[accel_adr_ + 2]};
}

double RailCart::rearAxleAngle(int rail) const { return data_->qpos[rear_axle_qpos_[rail]]; }

double RailCart::forwardSpeed() const {
  // Free joint velocity: linear part in world coordinates (qvel[0..2]).
  const Eigen::Vector3d v(data_->qvel[0], data_->qvel[1], data_->qvel[2]);
  return T_world_cart().linear().col(0).dot(v);
}

}  // namespace scanbench
