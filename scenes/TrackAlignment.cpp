#include "scenes/TrackAlignment.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

namespace scanbench {

namespace {

constexpr double kMargin = 10.0;  // the alignment is tabulated this far beyond both ends

/// Fraction of a curve's full curvature (and cant) at station s: ramps over the spirals.
double rampFraction(const CurveSpec& c, double s) {
  const double a = c.start_m, b = a + c.spiral_m, d = b + c.length_m, e = c.end_m();
  if (s <= a || s >= e) return 0.0;
  if (s < b) return (s - a) / c.spiral_m;
  if (s <= d) return 1.0;
  return (e - s) / c.spiral_m;
}

/// Integral of the curvature of one curve from its start to s (the heading it has added).
double headingAdded(const CurveSpec& c, double s) {
  const double k = 1.0 / c.radius_m, sp = c.spiral_m;
  const double a = c.start_m, b = a + sp, d = b + c.length_m, e = c.end_m();
  if (s <= a) return 0.0;
  if (s <= b) return k * (s - a) * (s - a) / (2 * sp);
  if (s <= d) return k * (sp / 2 + (s - b));
  if (s < e) return k * (sp / 2 + c.length_m + sp / 2 - (e - s) * (e - s) / (2 * sp));
  return k * (sp + c.length_m);
}

}  // namespace

bool TrackAlignmentOptions::IsValid(double length_m, std::string* error) const {
  auto fail = [&](const std::string& e) {
    if (error) *error = e;
    return false;
  };
  if (!(std::abs(grade_percent) <= 6.0)) return fail("grade_percent must be in [-6, 6]");
  if (!(cant_base_m > 1.0 && cant_base_m < 2.0)) return fail("cant_base_m must be in (1, 2)");
  double previous_end = 0.0;
  for (std::size_t i = 0; i < curves.size(); ++i) {
    const CurveSpec& c = curves[i];
    const std::string name = "curve " + std::to_string(i);
    if (!(std::abs(c.radius_m) >= 10.0)) return fail(name + ": |radius_m| must be at least 10");
    if (!(c.spiral_m >= 0 && c.length_m >= 0 && c.spiral_m + c.length_m > 0))
      return fail(name + ": spiral_m and length_m must be >= 0, not both 0");
    if (!(c.superelevation_mm >= 0 && c.superelevation_mm <= 200))
      return fail(name + ": superelevation_mm must be in [0, 200]");
    if (c.superelevation_mm > 0 && c.spiral_m <= 0)
      return fail(name + ": superelevation needs a spiral (spiral_m > 0) to ramp in");
    if (!(c.start_m >= previous_end)) return fail(name + ": starts before the previous curve ends");
    if (!(c.end_m() <= length_m)) return fail(name + ": ends beyond the track");
    previous_end = c.end_m();
  }
  return true;
}

TrackAlignment::TrackAlignment(const TrackAlignmentOptions& options, double length_m)
    : options_(options) {
  std::string error;
  if (!options_.IsValid(length_m, &error)) throw std::invalid_argument("alignment: " + error);
  identity_ = options_.curves.empty() && options_.grade_percent == 0.0;
  s0_ = -kMargin;
  const int n = static_cast<int>(std::ceil((length_m + 2 * kMargin) / step_)) + 1;
  xy_.resize(n);
  xy_[0] = {s0_, 0.0};  // the track starts along +x through the origin
  const double cos_pitch = std::cos(std::atan(options_.grade_percent / 100));
  // Three-point Gauss-Legendre per step: exact for the spirals' quadratic heading to ~1e-12 m.
  const double g[3] = {-std::sqrt(0.6), 0.0, std::sqrt(0.6)}, w[3] = {5.0 / 9, 8.0 / 9, 5.0 / 9};
  for (int i = 1; i < n; ++i) {
    const double mid = s0_ + (i - 0.5) * step_;
    Eigen::Vector2d d = Eigen::Vector2d::Zero();
    for (int q = 0; q < 3; ++q) {
      const double psi = heading(mid + g[q] * step_ / 2);
      d += w[q] * Eigen::Vector2d(std::cos(psi), std::sin(psi));
    }
    xy_[i] = xy_[i - 1] + cos_pitch * step_ / 2 * d;
  }
}

double TrackAlignment::curvature(double s) const {
  for (const auto& c : options_.curves)
    if (s > c.start_m && s < c.end_m()) return rampFraction(c, s) / c.radius_m;
  return 0.0;
}

double TrackAlignment::cantAngle(double s) const {
  for (const auto& c : options_.curves)
    if (s > c.start_m && s < c.end_m()) {
      const double e = rampFraction(c, s) * c.superelevation_mm * 1e-3;
      return (c.radius_m > 0 ? 1.0 : -1.0) * std::asin(e / options_.cant_base_m);
    }
  return 0.0;
}

double TrackAlignment::heading(double s) const {
  double psi = 0.0;
  for (const auto& c : options_.curves) psi += headingAdded(c, s);
  return psi;
}

Eigen::Vector3d TrackAlignment::centreline(double s) const {
  const double pitch = std::atan(options_.grade_percent / 100);
  const int last = static_cast<int>(xy_.size()) - 1;
  const int i = std::clamp(static_cast<int>(std::floor((s - s0_) / step_)), 0, last);
  const double si = s0_ + i * step_, h = s - si;
  Eigen::Vector2d xy = xy_[i];
  if (h != 0.0) {
    const double g[3] = {-std::sqrt(0.6), 0.0, std::sqrt(0.6)}, w[3] = {5.0 / 9, 8.0 / 9, 5.0 / 9};
    Eigen::Vector2d d = Eigen::Vector2d::Zero();
    for (int q = 0; q < 3; ++q) {
      const double psi = heading(si + h / 2 + g[q] * h / 2);
      d += w[q] * Eigen::Vector2d(std::cos(psi), std::sin(psi));
    }
    xy += std::cos(pitch) * h / 2 * d;
  }
  return {xy.x(), xy.y(), std::sin(pitch) * s};
}

Eigen::Isometry3d TrackAlignment::T_world_track(double s) const {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  if (identity_) {
    T.translation().x() = s;
    return T;
  }
  const double pitch = std::atan(options_.grade_percent / 100);
  // Yaw to the heading, pitch up the grade, roll the right side up by the cant.
  T.linear() = (Eigen::AngleAxisd(heading(s), Eigen::Vector3d::UnitZ()) *
                Eigen::AngleAxisd(-pitch, Eigen::Vector3d::UnitY()) *
                Eigen::AngleAxisd(-cantAngle(s), Eigen::Vector3d::UnitX()))
                   .toRotationMatrix();
  T.translation() = centreline(s);
  return T;
}

Eigen::Vector3d TrackAlignment::toWorld(const Eigen::Vector3d& p) const {
  if (identity_) return p;
  return T_world_track(p.x()) * Eigen::Vector3d(0.0, p.y(), p.z());
}

double TrackAlignment::station(const Eigen::Vector3d& p) const {
  if (identity_) return p.x();
  // Coarse: nearest tabulated point every 25 cm; fine: Newton on the tangential offset.
  const Eigen::Vector2d q = p.head<2>();
  const int stride = 25;
  double best = std::numeric_limits<double>::max();
  int best_i = 0;
  for (int i = 0; i < static_cast<int>(xy_.size()); i += stride) {
    const double d = (xy_[i] - q).squaredNorm();
    if (d < best) best = d, best_i = i;
  }
  // Newton on the offset along the tangent: a point c(s) + y Y + z Z of the frame at s has none.
  double s = s0_ + best_i * step_;
  for (int it = 0; it < 6; ++it) {
    const Eigen::Isometry3d T = T_world_track(s);
    const double ds = (p - T.translation()).dot(T.linear().col(0));
    s += ds;
    if (std::abs(ds) < 1e-10) break;
  }
  return s;
}

}  // namespace scanbench
