#include "sim/Vehicle.hpp"

#include <mujoco/mujoco.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>
#include <stdexcept>

namespace scanbench {

SpeedProfile SpeedProfile::cruise(double speed_mps, double ramp_s) {
  if (ramp_s <= 0) return SpeedProfile(SpeedKnots{{0.0, speed_mps}});
  return SpeedProfile(SpeedKnots{{0.0, 0.0}, {ramp_s, speed_mps}});
}

SpeedProfile::SpeedProfile(SpeedKnots knots) : knots_(std::move(knots)) {
  if (knots_.empty() || knots_[0][0] != 0.0)
    throw std::invalid_argument("speed profile: the first knot must be at t = 0 s");
  for (std::size_t i = 0; i < knots_.size(); ++i) {
    if (!(knots_[i][1] >= 0 && knots_[i][1] <= 20))
      throw std::invalid_argument("speed profile: knot " + std::to_string(i) + ": speed must be in [0, 20] m/s");
    if (i > 0 && !(knots_[i][0] > knots_[i - 1][0]))
      throw std::invalid_argument("speed profile: knot " + std::to_string(i) + ": times must increase");
  }
  if (maxSpeed() <= 0) throw std::invalid_argument("speed profile: the vehicle never moves");
}

double SpeedProfile::speedAt(double t) const {
  if (t <= knots_.front()[0]) return knots_.front()[1];
  for (std::size_t i = 1; i < knots_.size(); ++i)
    if (t < knots_[i][0]) {
      const double u = (t - knots_[i - 1][0]) / (knots_[i][0] - knots_[i - 1][0]);
      return knots_[i - 1][1] + u * (knots_[i][1] - knots_[i - 1][1]);
    }
  return knots_.back()[1];
}

double SpeedProfile::distanceAt(double t) const {
  double d = 0;
  for (std::size_t i = 1; i < knots_.size(); ++i) {
    const double t0 = knots_[i - 1][0], t1 = std::min(t, knots_[i][0]);
    if (t1 <= t0) return d;
    d += 0.5 * (knots_[i - 1][1] + speedAt(t1)) * (t1 - t0);
  }
  return d + knots_.back()[1] * std::max(0.0, t - knots_.back()[0]);
}

double SpeedProfile::timeAtDistance(double d) const {
  if (d <= 0) return 0.0;
  double covered = 0;
  for (std::size_t i = 1; i < knots_.size(); ++i) {
    const double t0 = knots_[i - 1][0], dt = knots_[i][0] - t0;
    const double v0 = knots_[i - 1][1], a = (knots_[i][1] - v0) / dt;
    const double segment = 0.5 * (v0 + knots_[i][1]) * dt;
    if (covered + segment >= d) {
      const double r = d - covered;  // solve v0 s + a s^2 / 2 = r for s in [0, dt]
      if (std::abs(a) < 1e-12) return t0 + r / v0;
      return t0 + (-v0 + std::sqrt(std::max(0.0, v0 * v0 + 2 * a * r))) / a;
    }
    covered += segment;
  }
  const double v = knots_.back()[1];
  return v > 0 ? knots_.back()[0] + (d - covered) / v : std::numeric_limits<double>::infinity();
}

double SpeedProfile::maxSpeed() const {
  double v = 0;
  for (const auto& k : knots_) v = std::max(v, k[1]);
  return v;
}

double SpeedProfile::stopTime() const {
  return knots_.back()[1] > 0 ? std::numeric_limits<double>::infinity() : knots_.back()[0];
}

Eigen::Isometry3d Vehicle::T_world_cart_at(double t) const {
  const Eigen::Isometry3d now = T_world_cart();
  const double t_now = time();
  if (!(previous_t_ >= 0 && t < t_now && t >= previous_t_ && t_now > previous_t_)) return now;
  const double u = (t - previous_t_) / (t_now - previous_t_);
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = Eigen::Quaterniond(previous_T_.linear()).slerp(u, Eigen::Quaterniond(now.linear())).toRotationMatrix();
  T.translation() = (1 - u) * previous_T_.translation() + u * now.translation();
  return T;
}

bool MountOptions::IsValid(std::string* error) const {
  if (!(frequency_hz >= 2 && frequency_hz <= 200) || !(damping_ratio > 0 && damping_ratio <= 2) ||
      !(camera_mass_kg > 0 && camera_mass_kg <= 20)) {
    if (error) *error = "mount: frequency_hz must be in [2, 200], damping_ratio in (0, 2], camera_mass_kg in (0, 20]";
    return false;
  }
  return true;
}

std::string compliantMountsXml(const MountOptions& o, const std::vector<Eigen::Isometry3d>& T_body_cam) {
  std::ostringstream x;
  x.precision(9);
  if (!o.compliant) return "";
  for (std::size_t c = 0; c < T_body_cam.size(); ++c) {
    const Eigen::Vector3d p = T_body_cam[c].translation();
    const Eigen::Quaterniond q(T_body_cam[c].linear());
    // The camera's housing (24.9 x 6.6 x 6.7 cm) behind its optical centre, the pivot.
    x << "      <body name=\"mount" << c << "\" pos=\"" << p.x() << " " << p.y() << " " << p.z() << "\" quat=\"" << q.w()
      << " " << q.x() << " " << q.y() << " " << q.z() << "\">\n";
    for (const char* axis : {"x", "y", "z"})
      x << "        <joint name=\"mount" << c << "_" << axis << "\" type=\"hinge\" axis=\"" << (axis[0] == 'x' ? "1 0 0" : axis[0] == 'y' ? "0 1 0" : "0 0 1")
        << "\"/>\n";
    x << "        <geom type=\"box\" size=\"0.125 0.033 0.034\" pos=\"0 0 -0.04\" mass=\"" << o.camera_mass_kg
      << "\" contype=\"0\" conaffinity=\"0\"/>\n"
      << "      </body>\n";
  }
  return x.str();
}

void Vehicle::load(const std::string& xml, const std::string& name) {
  mujoco_ = std::make_unique<MujocoModel>(xml, name);
  model_ = mujoco_->model();
  data_ = mujoco_->data();
  gyro_adr_ = model_->sensor_adr[mujoco_->id(mjOBJ_SENSOR, "gyro")];
  accel_adr_ = model_->sensor_adr[mujoco_->id(mjOBJ_SENSOR, "accelerometer")];
  velocity_adr_ = model_->sensor_adr[mujoco_->id(mjOBJ_SENSOR, "velocity")];
}

double Vehicle::time() const { return stepped_ ? data_->time - model_->opt.timestep : data_->time; }

void Vehicle::advanceTo(double t) {
  while (time() < t - 1e-9) {
    previous_T_ = T_world_cart();
    previous_t_ = time();
    beforeStep();
    // Sensors (the IMU's acceleration needs a pass of its own over the bodies) only on the
    // step whose pre-step state is the one read at t.
    if (data_->time >= t - 1e-9) model_->opt.disableflags &= ~mjDSBL_SENSOR;
    else model_->opt.disableflags |= mjDSBL_SENSOR;
    mj_step(model_, data_);
    checkMujocoState(model_, data_);
    stepped_ = true;
  }
}

Eigen::Vector3d Vehicle::gyro() const { return Eigen::Map<const Eigen::Vector3d>(data_->sensordata + gyro_adr_); }

Eigen::Vector3d Vehicle::specificForce() const {
  return Eigen::Map<const Eigen::Vector3d>(data_->sensordata + accel_adr_);
}

double Vehicle::forwardSpeed() const { return data_->sensordata[velocity_adr_]; }

Eigen::Isometry3d Vehicle::bodyPose(int b) const {
  const double* q = data_->xquat + 4 * b;
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = Eigen::Quaterniond(q[0], q[1], q[2], q[3]).normalized().toRotationMatrix();
  T.translation() = Eigen::Map<const Eigen::Vector3d>(data_->xpos + 3 * b);
  return T;
}

void Vehicle::setUpMounts(const MountOptions& o, int cameras, int body) {
  if (!o.compliant) return;
  mjModel_* m = model_;
  mjData_* d = data_;
  mount_parent_ = body;
  mj_forward(m, d);
  const double w = 2 * M_PI * o.frequency_hz;
  for (int c = 0; c < cameras; ++c) {
    const std::string name = "mount" + std::to_string(c);
    const int b = mj_name2id(m, mjOBJ_BODY, name.c_str());
    if (b < 0) throw std::runtime_error("MuJoCo: the model has no '" + name + "'");
    mount_body_.push_back(b);
    Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
    T.linear() = Eigen::Quaterniond(m->body_quat[4 * b], m->body_quat[4 * b + 1], m->body_quat[4 * b + 2],
                                    m->body_quat[4 * b + 3]).toRotationMatrix();
    T.translation() = Eigen::Vector3d(m->body_pos[3 * b], m->body_pos[3 * b + 1], m->body_pos[3 * b + 2]);
    T_parent_mount_.push_back(T);
    // Each hinge's stiffness and damping from its own inertia (the diagonal of the joint-space
    // inertia matrix at rest): I w^2 and 2 zeta I w.
    for (const char* axis : {"_x", "_y", "_z"}) {
      const int j = mj_name2id(m, mjOBJ_JOINT, (name + axis).c_str());
      const int dof = m->jnt_dofadr[j];
      const double inertia = d->qM[m->dof_Madr[dof]];
      m->jnt_stiffness[j] = inertia * w * w;
      m->dof_damping[dof] = 2 * o.damping_ratio * inertia * w;
    }
  }
}

Eigen::Isometry3d Vehicle::mountDeflection(int camera) const {
  if (mount_body_.empty()) return Eigen::Isometry3d::Identity();
  const Eigen::Isometry3d rest = bodyPose(mount_parent_) * T_parent_mount_.at(camera);
  return rest.inverse() * bodyPose(mount_body_.at(camera));
}

}  // namespace scanbench
