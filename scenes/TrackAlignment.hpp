#pragma once
/// Horizontal and vertical alignment of a track: tangents, clothoid transition spirals and
/// circular curves with superelevation, on a constant grade. Worlds are built in track
/// coordinates (x = station s along the centreline, y to the left, z up from the tie tops) and
/// mapped to the world by the alignment's frame at each station.
#include <Eigen/Geometry>
#include <string>
#include <vector>

namespace scanbench {

/// One curve: a clothoid spiral of `spiral_m` in which the curvature and the cant ramp up
/// linearly, a circular body of `length_m` at radius `radius_m` (positive: curving to the
/// left), and a mirror spiral out. Stations are along the centreline.
struct CurveSpec {
  double start_m = 0.0;              ///< station where the entry spiral begins
  double spiral_m = 0.0;
  double length_m = 0.0;             ///< circular body
  double radius_m = 0.0;             ///< signed; |radius| >= 10 m
  double superelevation_mm = 0.0;    ///< height of the outer rail over the inner, in the body
  double end_m() const { return start_m + 2 * spiral_m + length_m; }
};

struct TrackAlignmentOptions {
  std::vector<CurveSpec> curves;     ///< in station order, not overlapping
  double grade_percent = 0.0;        ///< rise per 100 m along the track (constant)
  double cant_base_m = 1.5;          ///< distance over which superelevation is measured
  /// Checks the curves against a track of `length_m`.
  bool IsValid(double length_m, std::string* error) const;
};

class TrackAlignment {
 public:
  /// A straight, level track along +x: the identity map.
  TrackAlignment() = default;
  /// Throws std::invalid_argument when the options are invalid for `length_m`.
  TrackAlignment(const TrackAlignmentOptions& options, double length_m);

  /// True when the map from track to world coordinates is the identity.
  bool identity() const { return identity_; }
  /// Frame at station s: x along the centreline's tangent, y to the left and z up, both rolled
  /// by the cant; origin on the centreline at tie-top level. Tangent beyond the ends.
  Eigen::Isometry3d T_world_track(double s) const;
  /// A point in track coordinates (x = station) in the world.
  Eigen::Vector3d toWorld(const Eigen::Vector3d& p_track) const;
  /// The station nearest to a world point (its projection on the centreline).
  double station(const Eigen::Vector3d& p_world) const;
  /// Signed curvature (1/m, positive to the left) and cant angle (rad, positive: right side up).
  double curvature(double s) const;
  double cantAngle(double s) const;
  /// Heading of the tangent in the horizontal plane (rad from +x, counter-clockwise).
  double heading(double s) const;
  const TrackAlignmentOptions& options() const { return options_; }

 private:
  Eigen::Vector3d centreline(double s) const;

  TrackAlignmentOptions options_;
  bool identity_ = true;
  double s0_ = 0.0, step_ = 0.01;
  std::vector<Eigen::Vector2d> xy_;  ///< horizontal centreline at s0_ + i * step_
};

}  // namespace scanbench
