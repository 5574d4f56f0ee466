#pragma once
/// Trajectory metrics (TUM RGB-D benchmark definitions, Sturm et al. 2012) and defect matching.
#include <Eigen/Geometry>
#include <string>
#include <vector>

#include "core/Pose.hpp"

namespace scanbench {

/// Rigid transform (no scale) minimising sum |T * source_i - target_i|^2 (Umeyama 1991).
Eigen::Isometry3d alignRigid(const std::vector<Eigen::Vector3d>& source,
                             const std::vector<Eigen::Vector3d>& target);

struct TrajectoryMetrics {
  int poses = 0;                 ///< associated pose pairs
  double ate_rmse_m = 0.0;       ///< absolute trajectory error after rigid alignment
  double ate_max_m = 0.0;
  double rpe_trans_rmse_m = 0.0; ///< relative pose error over consecutive frames
  double rpe_rot_rmse_rad = 0.0;
  double drift_percent = 0.0;    ///< end-point error of the first->last relative motion / path
  double path_length_m = 0.0;    ///< of the true trajectory
  /// The consecutive-frame translation error split along the true motion of the pair (the
  /// direction repeated track structure leaves weakly constrained) and across it.
  double along_track_rmse_m = 0.0;
  double along_track_mean_m = 0.0;       ///< > 0: the estimate travels too far
  double cross_track_rmse_m = 0.0;
  double along_track_drift_percent = 0.0;  ///< sum of along-track errors / path length
  /// Relative pose error over 1 m of true path (RPE per metre); 0 when the path is shorter.
  double rpe_1m_trans_rmse_m = 0.0;
  double rpe_1m_rot_rmse_rad = 0.0;
  Eigen::Isometry3d T_truth_estimate = Eigen::Isometry3d::Identity();  ///< ATE alignment
  /// Alignment from positions and orientations together: determined even when the trajectory is
  /// a straight line (where positions leave the rotation about the line free). Use it to take
  /// map-frame results (detections) into the world.
  Eigen::Isometry3d T_truth_estimate_full = Eigen::Isometry3d::Identity();
};

/// Associates estimate to truth by time stamp (within `max_dt_s`) and computes the metrics.
/// Throws InputError when fewer than 3 poses associate.
TrajectoryMetrics evaluateTrajectory(const Trajectory& estimate, const Trajectory& truth,
                                     double max_dt_s = 0.01);

struct DefectPoint {
  std::string type;
  Eigen::Vector3d position = Eigen::Vector3d::Zero();
};

struct DefectMatch {
  int true_positives = 0;
  int false_positives = 0;
  int false_negatives = 0;
  double precision = 0.0;
  double recall = 0.0;
  double f1 = 0.0;
  std::vector<int> detection_to_truth;  ///< index of the matched truth, -1 if none
};

/// Greedy one-to-one matching by distance (closest pairs first) within `tolerance_m`.
DefectMatch matchDefects(const std::vector<DefectPoint>& detected,
                         const std::vector<DefectPoint>& truth, double tolerance_m);

}  // namespace scanbench
