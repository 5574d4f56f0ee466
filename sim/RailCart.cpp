#include "sim/RailCart.hpp"

#include <mujoco/mujoco.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <sstream>
#include <stdexcept>

namespace scanbench {

RailPad railPad(const RailGeometry& g, int rail, double station) {
  const TrackAlignment& A = g.alignment;
  const double y = g.rail_center_y_m[rail];
  const auto surface = [&](double s) { return A.toWorld({s, y, g.rail_top_z_m + g.railDip(s)}); };
  const Eigen::Vector3d ex = (surface(station + 0.01) - surface(station - 0.01)).normalized();
  const Eigen::Vector3d up = A.T_world_track(station).linear().col(2);
  const Eigen::Vector3d ez = (up - up.dot(ex) * ex).normalized();
  Eigen::Matrix3d R;
  R << ex, ez.cross(ex), ez;
  return {surface(station) - kRailPadHalfHeight_m * ez, Eigen::Quaterniond(R)};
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
  // MuJoCo needs a contact time constant of at least two steps (it silently stiffens less).
  if (!(contact_timeconst_s >= 2 * timestep_s && contact_timeconst_s <= 0.1))
    return fail("contact_timeconst_s must be in [2 timesteps, 0.1]");
  if (ramp_s < 0) return fail("ramp_s must be >= 0");
  if (std::string e; !mount.IsValid(&e)) return fail(e.c_str());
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

std::string railCartXml(const RailGeometry& g, const RailCartOptions& o, const std::vector<Eigen::Isometry3d>& T_cart_cam) {
  std::ostringstream x;
  x.precision(9);
  const double R = o.wheel_radius_m;
  const double head_half = g.head_width_m / 2;
  // MuJoCo takes the larger of two geoms' friction: treads (default 0.8) grip the railhead
  // with 0.8, flanges (flange_friction) rub its gauge face with flange_friction.
  x << "<mujoco model=\"rail_cart\">\n"
    << "  <option timestep=\"" << o.timestep_s << "\" integrator=\"implicit\" gravity=\"0 0 -9.81\"/>\n"
    << "  <default><geom friction=\"0.8 0.005 0.0001\" solref=\"" << o.contact_timeconst_s
    << " 1\" solimp=\"0.95 0.99 0.001\"/></default>\n"
    << "  <worldbody>\n";
  // One pad per wheel (fl, fr, rl, rr), each colliding with its own wheel only (a bit of
  // its own in contype/conaffinity); the front ones frictionless (MuJoCo takes the larger
  // condim of a pair: the guards keep theirs).
  const TrackAlignment& A = g.alignment;
  for (int w = 0; w < 4; ++w) {
    const int r = w % 2;
    const double station = o.start_x_m + (w < 2 ? 0.5 : -0.5) * o.wheelbase_m;
    const RailPad pad = railPad(g, r, station);
    const Eigen::Vector3d& c = pad.centre;
    const Eigen::Quaterniond& q = pad.rotation;
    x << "    <body name=\"pad" << w << "\" mocap=\"true\" pos=\"" << c.x() << " " << c.y() << " " << c.z()
      << "\" quat=\"" << q.w() << " " << q.x() << " " << q.y() << " " << q.z() << "\"><geom type=\"box\" size=\""
      << kRailPadHalfLength_m << " " << head_half << " " << kRailPadHalfHeight_m << "\" condim=\"" << (w < 2 ? 1 : 3)
      << "\" contype=\"" << (2 << w)
      << "\" conaffinity=\"0\" friction=\"" << o.flange_friction << " 0.005 0.0001\"/></body>\n";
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
    << "      <site name=\"imu\" pos=\"0 0 " << kImuHeight_m << "\"/>\n"
    << "      <site name=\"origin\"/>\n";
  const char* names[2][2] = {{"fl", "fr"}, {"rl", "rr"}};
  for (int a = 0; a < 2; ++a) {
    const double ax = a == 0 ? o.wheelbase_m / 2 : -o.wheelbase_m / 2;
    for (int r = 0; r < 2; ++r) {
      const double y = g.rail_center_y_m[r];
      // The tread: a sphere on its pad (an analytic contact, where a cylinder on a box takes
      // MuJoCo's general convex search, more than half of a step's time). The flange: the
      // thesis's guard disc on the gauge side, as a short capsule on the body below the
      // railhead's top, `flange_clearance_m` from its gauge face (sliding, as a guard does).
      const double inner = y > 0 ? -1.0 : 1.0;
      const double guard_r = 0.005, guard_y = y + inner * (head_half + o.flange_clearance_m + guard_r);
      const double guard_z = -std::min(o.flange_height_m, 2 * kRailPadHalfHeight_m) / 2;
      const int bit = 2 << (2 * a + r);
      x << "      <geom name=\"guard_" << names[a][r] << "\" type=\"capsule\" fromto=\"" << ax - 0.04 << " " << guard_y
        << " " << guard_z << " " << ax + 0.04 << " " << guard_y << " " << guard_z << "\" size=\"" << guard_r
        << "\" mass=\"0.3\" contype=\"0\" conaffinity=\"" << bit << "\" friction=\"" << o.flange_friction
        << " 0.005 0.0001\"/>\n";
      // The front wheels roll free: a frictionless sphere carries what a free wheel does (its
      // load, no traction), with two fewer joints and friction rows in every step. The rear
      // wheels are driven and turn the encoders.
      if (a == 0) {
        x << "      <geom name=\"tread_" << names[a][r] << "\" type=\"sphere\" pos=\"" << ax << " " << y << " " << R
          << "\" size=\"" << R << "\" mass=\"1.5\" condim=\"1\" contype=\"0\" conaffinity=\"" << bit << "\"/>\n";
        continue;
      }
      x << "      <body name=\"wheel_" << names[a][r] << "\" pos=\"" << ax << " " << y << " " << R << "\">\n"
        << "        <joint name=\"axle_" << names[a][r] << "\" type=\"hinge\" axis=\"0 1 0\" damping=\"0.01\"/>\n"
        << "        <geom name=\"tread_" << names[a][r] << "\" type=\"sphere\" size=\"" << R << "\" mass=\"1.5\" contype=\"0\" conaffinity=\""
        << bit << "\"/>\n"
        << "      </body>\n";
    }
  }
  x << compliantMountsXml(o.mount, T_cart_cam);
  x << "    </body>\n  </worldbody>\n  <actuator>\n";
  for (int r = 0; r < 2; ++r)
    x << "    <velocity name=\"drive_" << names[1][r] << "\" joint=\"axle_" << names[1][r]
      << "\" kv=\"" << o.servo_gain << "\"/>\n";
  x << "  </actuator>\n  <sensor>\n"
    << "    <gyro name=\"gyro\" site=\"imu\"/>\n"
    << "    <accelerometer name=\"accelerometer\" site=\"imu\"/>\n"
    << "    <velocimeter name=\"velocity\" site=\"origin\"/>\n"
    << "    <jointpos name=\"encoder_rl\" joint=\"axle_rl\"/>\n"
    << "    <jointpos name=\"encoder_rr\" joint=\"axle_rr\"/>\n"
    << "  </sensor>\n</mujoco>\n";
  return x.str();
}

RailCart::RailCart(const RailGeometry& track, const RailCartOptions& options, const std::vector<Eigen::Isometry3d>& T_cart_cam)
    : options_(options) {
  std::string error;
  if (!options_.IsValid(&error)) throw std::invalid_argument("vehicle: " + error);
  profile_ = options_.profile();
  xml_ = railCartXml(track, options_, T_cart_cam);
  load(xml_, "rail_cart.xml");
  body_ = mujoco_->id(mjOBJ_BODY, "cart");
  for (int r = 0; r < 2; ++r)
    encoder_adr_[r] = model_->sensor_adr[mujoco_->id(mjOBJ_SENSOR, r == 0 ? "encoder_rl" : "encoder_rr")];
  track_ = track;
  const char* treads[4] = {"tread_fl", "tread_fr", "tread_rl", "tread_rr"};
  for (int w = 0; w < 4; ++w) {
    tread_geom_[w] = mujoco_->id(mjOBJ_GEOM, treads[w]);
    pad_mocap_[w] = model_->body_mocapid[mujoco_->id(mjOBJ_BODY, ("pad" + std::to_string(w)).c_str())];
  }
  mj_forward(model_, data_);
  movePads(true);
  setUpMounts(options_.mount, static_cast<int>(T_cart_cam.size()), body_);
  mj_forward(model_, data_);
}

RailCart::~RailCart() = default;

void RailCart::beforeStep() {
  const double setpoint = profile_.speedAt(data_->time) / options_.wheel_radius_m;
  for (int i = 0; i < model_->nu; ++i) data_->ctrl[i] = setpoint;
  movePads(false);
}

void RailCart::movePads(bool force) {
  for (int w = 0; w < 4; ++w) {
    const mjtNum* p = data_->geom_xpos + 3 * tread_geom_[w];
    const Eigen::Vector3d at(p[0], p[1], p[2]);
    if (!force && (at - pad_at_[w]).squaredNorm() < 1e-6) continue;  // within 1 mm of where it was placed
    pad_at_[w] = at;
    const RailPad pad = railPad(track_, w % 2, track_.alignment.station(at));
    for (int i = 0; i < 3; ++i) data_->mocap_pos[3 * pad_mocap_[w] + i] = pad.centre[i];
    data_->mocap_quat[4 * pad_mocap_[w]] = pad.rotation.w();
    data_->mocap_quat[4 * pad_mocap_[w] + 1] = pad.rotation.x();
    data_->mocap_quat[4 * pad_mocap_[w] + 2] = pad.rotation.y();
    data_->mocap_quat[4 * pad_mocap_[w] + 3] = pad.rotation.z();
  }
}

Eigen::Isometry3d RailCart::T_world_cart() const { return bodyPose(body_); }

double RailCart::rearAxleAngle(int rail) const { return data_->sensordata[encoder_adr_[rail]]; }


}  // namespace scanbench
