#pragma once
/// Poses, timed trajectories and the TUM RGB-D trajectory format.
#include <Eigen/Geometry>
#include <memory>
#include <string>
#include <vector>

namespace scanbench {

/// A pose with its time stamp (seconds). `T` maps points of the moving frame into the reference.
struct TimedPose {
  double t = 0.0;
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
};
using Trajectory = std::vector<TimedPose>;

/// Writes "timestamp tx ty tz qx qy qz qw" lines (TUM RGB-D), atomically (temp file + rename).
void writeTumTrajectory(const std::string& path, const Trajectory& trajectory,
                        const std::string& comment = "");
/// Reads a TUM trajectory; throws InputError naming the file and line on malformed input.
/// Writes a TUM trajectory pose by pose (bounded memory on long runs); commit() puts it in place.
class TumTrajectoryWriter {
 public:
  TumTrajectoryWriter(const std::string& path, const std::string& comment);
  ~TumTrajectoryWriter();
  void add(double t, const Eigen::Isometry3d& T);
  void commit();

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

Trajectory readTumTrajectory(const std::string& path);

/// Pose at time t by linear/slerp interpolation; clamps outside the trajectory's span.
/// The trajectory must be sorted by time and non-empty.
Eigen::Isometry3d interpolatePose(const Trajectory& trajectory, double t);

/// Projects the rotation part back onto SO(3). Chained products of poses (velocity priors,
/// T_prev * T_prev^-1 * T) otherwise lose orthonormality geometrically fast.
Eigen::Isometry3d orthonormalized(const Eigen::Isometry3d& T);

/// exp map of a twist (omega, v) as used by the Gauss-Newton updates: rotation by |omega|
/// about omega, then translation v (first-order SE(3) retraction).
Eigen::Isometry3d expTwist(const Eigen::Matrix<double, 6, 1>& omega_v);
/// Its inverse: (rotation vector, translation) of T.
Eigen::Matrix<double, 6, 1> logTwist(const Eigen::Isometry3d& T);

/// The pose whose stamp is nearest t (the earlier on a tie), or null when none lies within
/// max_dt_s. The trajectory must be sorted by time.
const TimedPose* nearestPose(const Trajectory& trajectory, double t, double max_dt_s);

}  // namespace scanbench
