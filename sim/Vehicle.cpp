#include "sim/Vehicle.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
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

}  // namespace scanbench
