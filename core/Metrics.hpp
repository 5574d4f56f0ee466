#pragma once
/// Trajectory metrics (TUM RGB-D benchmark definitions, Sturm et al. 2012) and defect matching.
#include <Eigen/Geometry>
#include <limits>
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
  /// Truth: half the defect's size (a pothole's radius, half a crack's length); a detection
  /// within the tolerance of this footprint matches it. 0 for point-like defects.
  double radius_m = 0.0;
  double height_mm = std::numeric_limits<double>::quiet_NaN();  ///< raised +, sunk -; NaN: none
};

struct DefectMatch {
  int true_positives = 0;
  int false_positives = 0;
  int false_negatives = 0;
  /// Unmatched detections inside the footprint of a matched extended defect (pieces of one
  /// long crack): neither true nor false positives.
  int fragments = 0;
  double precision = 0.0;
  double recall = 0.0;
  double f1 = 0.0;
  std::vector<int> detection_to_truth;  ///< index of the matched truth, -1 if none
  std::vector<int> fragment_of;         ///< index of the truth a fragment lies in, -1 if none
};

/// Greedy one-to-one matching, closest pairs first, of detections within `tolerance_m` of a
/// true defect's footprint (its position, or the disc of radius_m about it), whatever their types.
DefectMatch matchDefects(const std::vector<DefectPoint>& detected,
                         const std::vector<DefectPoint>& truth, double tolerance_m);

/// Scores of one defect type. A true defect is `found` if any detection matched it, `typed`
/// if that detection also carries its type; precision is over the detections of the type.
struct TypeScore {
  std::string type;
  int truth = 0, detected = 0, found = 0, typed = 0;
  double precision = 0.0, recall = 0.0, f1 = 0.0;  ///< recall: typed / truth
  double found_recall = 0.0;                       ///< found / truth
  double position_error_mean_m = 0.0;              ///< over the found, NaN if none
  double height_error_mean_mm = 0.0;               ///< detected - true height, NaN if none
  double height_error_rms_mm = 0.0;
};

/// Per type, in order of first appearance in the truth, then in the detections.
std::vector<TypeScore> scoreDefectTypes(const std::vector<DefectPoint>& detected,
                                        const std::vector<DefectPoint>& truth, const DefectMatch& match);

}  // namespace scanbench
