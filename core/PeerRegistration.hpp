#pragma once
/// The registration methods scanbench compares with its own, run on the same rig frames:
/// PCL's point-to-plane ICP, GICP and NDT, and the thesis's pipeline (SIFT features on the
/// color images + RANSAC rigid fit on their 3-D points -> PCL point-to-point ICP -> PCL NDT
/// seeded by ICP). PCL's templates are compiled in this library's one translation unit
/// (PCL_NO_PRECOMPILE), so the peers run code built like ours rather than Debian's baseline build.
#include <string>
#include <vector>

#include "core/Registration.hpp"

namespace scanbench {

enum class RegistrationMethod { kOurs, kPclIcp, kPclGicp, kPclNdt, kThesis };

/// The names `registration.method` takes: ours, pcl_icp, pcl_gicp, pcl_ndt, thesis.
const std::vector<std::string>& registrationMethodNames();
std::string registrationMethodName(RegistrationMethod method);
/// Throws std::invalid_argument naming the known methods.
RegistrationMethod parseRegistrationMethod(const std::string& name);

struct PeerOptions {
  double voxel_m = 0.01;                ///< voxel grid of both clouds (both cameras, cart frame)
  double max_correspondence_m = 0.02;   ///< ICP and GICP
  int max_iterations = 50;
  double ndt_resolution_m = 0.05;
  double ndt_step_m = 0.02;
  // Thesis pipeline: SIFT on the registered color images, Lowe's ratio test, RANSAC.
  double sift_ratio = 0.8;
  int ransac_iterations = 500;
  double ransac_inlier_m = 0.01;
  int min_feature_inliers = 8;          ///< fewer: ICP starts from the motion prior instead
  /// ... and the consensus must hold this fraction of the matches: on repeated structure (ties,
  /// rail, ballast) between frames that do not overlap, a few chance matches agree on a shift
  /// of a whole frame (8 of 51 in a test; 254 of 311 where frames overlap).
  double min_feature_inlier_fraction = 0.25;
  bool IsValid(std::string* error) const;
};

/// Extra outcome of a peer registration, for the report.
struct PeerDiagnostics {
  int source_points = 0;                ///< after the voxel grid
  int target_points = 0;
  bool converged = false;               ///< the PCL method's own flag
  int feature_matches = 0;              ///< thesis: SIFT matches passing the ratio test
  int feature_inliers = 0;              ///< thesis: RANSAC inliers (0: prior used instead)
};

/// Pose of `source` such that it fits `target` (pose `T_map_cart_target`), by `method`
/// (not kOurs) from `T_map_cart_init`. The verdict is evaluateToFrame's with `verdict`, so that
/// every method is judged by the same checks; a PCL method that does not converge fails too.
RegistrationResult registerPeer(RegistrationMethod method, const RigView& source,
                                const RigView& target, const Eigen::Isometry3d& T_map_cart_target,
                                const Eigen::Isometry3d& T_map_cart_init, const PeerOptions& options,
                                const IcpOptions& verdict, PeerDiagnostics* diagnostics = nullptr);

}  // namespace scanbench
