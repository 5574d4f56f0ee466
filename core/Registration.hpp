#pragma once
/// Rig registration by point-to-plane ICP: projective association against a previous rig frame
/// (organised depth images, no search structure) and nearest-neighbour association against a
/// point map. Both cameras of the rig are solved jointly through their known extrinsics.
#include <Eigen/Core>
#include <Eigen/Geometry>
#include <string>
#include <vector>

#include "core/OrganizedCloud.hpp"

namespace scanbench {

class PointMap;

/// A rig frame prepared for registration: per camera organised cloud, intrinsics and extrinsic.
/// Registration associates the source's i-th cloud with the target's i-th; `T_cart_cam` is
/// where the cloud was taken in its view's cart frame (a target assembled from older frames of
/// some cameras carries their poses there).
struct RigView {
  std::vector<OrganizedCloud> clouds;
  std::vector<PinholeCamera> intrinsics;
  std::vector<Eigen::Isometry3d> T_cart_cam;
  std::vector<int> cameras;  ///< the rig's camera of each cloud

  /// Appends `from`'s k-th cloud with its intrinsics and camera, taken at `T_cart_cam_k`.
  void append(const RigView& from, std::size_t k, const Eigen::Isometry3d& T_cart_cam_k) {
    clouds.push_back(from.clouds[k]);
    intrinsics.push_back(from.intrinsics[k]);
    T_cart_cam.push_back(T_cart_cam_k);
    cameras.push_back(from.cameras[k]);
  }
  /// ... where `from` has it.
  void append(const RigView& from, std::size_t k) { append(from, k, from.T_cart_cam[k]); }
};

struct IcpOptions {
  /// Coarse-to-fine: pixel stride of the source samples and correspondence gate per level.
  std::vector<int> sample_stride_px = {8, 4, 2};
  std::vector<double> max_correspondence_m = {0.04, 0.015, 0.008};
  int max_iterations_per_level = 15;
  double convergence_step = 3e-5;   ///< |rotation (rad)| + |translation (m)| of an update
  /// Every level but the finest also stops once an update's decrease of the summed squared
  /// residual (xi^T H xi, Gauss-Newton's) is below this many of its residuals' variance: with
  /// few samples the steps then follow the noise of which target pixels they meet (the rail
  /// benchmark's coarsest level went on at 0.2-0.7 (mm + mrad) a step, 15 iterations, never
  /// reaching convergence_step). 0: only convergence_step and max_iterations_per_level stop a
  /// level.
  double coarse_stop_variances = 2.0;
  double huber_m = 0.003;           ///< Huber kernel scale on point-to-plane residuals
  double min_normal_dot = 0.7;      ///< reject pairs whose normals disagree more than this
  /// Frame-to-frame: the target's point and normal interpolated where the source point
  /// projects, rather than its nearest pixel's (whose offset along the surface turns the
  /// normals' small errors into residual). On the 100 m rail survey it cut the chained ATE
  /// from 126.8 to 38.6 mm but raised the pose graph's from 7.0 to 12.4 mm: off by default.
  bool subpixel_target = false;
  // Failure detection (the result's `ok`):
  double min_inlier_ratio = 0.3;    ///< correspondences / source samples at the finest level
  double max_rmse_m = 0.006;        ///< point-to-plane RMSE at the finest level
  /// Smallest eigenvalue of the 6x6 normal matrix per correspondence, (omega, v) in (rad, m):
  /// degeneracy. A bare plane still shows about 2e-4 (the normals' noise), rail frames 5e-3
  /// (a short sparse test track) to 1e-2 (the demo's ballast).
  double min_information = 1e-3;
  /// Degeneracy-aware update: a direction of the normal matrix with less information than
  /// min_information is not updated, so it keeps the start's value (the motion prior) while
  /// the constrained directions are solved (solution remapping, Zhang & Singh 2016). The
  /// result still fails the conditioning check; RegistrationResult::degenerate says so.
  bool degenerate_from_prior = true;
  /// The color term of frame-to-frame registration (off by default; see PhotometricOptions):
  /// each geometric correspondence also adds the difference of the two frames' texture at the
  /// projection.
  PhotometricOptions photometric;
  bool IsValid(std::string* error) const;
};

struct RegistrationResult {
  Eigen::Isometry3d T_map_cart = Eigen::Isometry3d::Identity();
  bool ok = false;                  ///< converged and passed every failure check
  std::string failure;              ///< why not, when !ok
  int iterations = 0;
  int correspondences = 0;
  double inlier_ratio = 0.0;
  double rmse_m = 0.0;
  double min_information = 0.0;     ///< see IcpOptions::min_information
  int photometric_correspondences = 0;  ///< color residuals at the finest level
  double photometric_rmse_m = 0.0;      ///< their RMS, weighted to metres
  /// Failed only the conditioning check: with degenerate_from_prior the pose is the geometry's
  /// in `prior_directions` fewer than 6 directions and the start's in the rest.
  bool degenerate = false;
  int prior_directions = 0;
  /// Degenerate, but solved in the directions the geometry constrains: usable with the prior.
  bool partial() const { return degenerate && prior_directions > 0; }
  Eigen::Matrix<double, 6, 6> H = Eigen::Matrix<double, 6, 6>::Zero();  ///< (omega, v) info
};

/// Pose of `source` such that its points lie on the surfaces of `target`, whose pose is
/// `T_map_cart_target`. Each camera of the source is associated with the same camera of the
/// target by projecting into the target's depth image.
RegistrationResult registerToFrame(const RigView& source, const RigView& target,
                                   const Eigen::Isometry3d& T_map_cart_target,
                                   const Eigen::Isometry3d& T_map_cart_init,
                                   const IcpOptions& options);

/// The statistics and verdict `registerToFrame` would give at `T_map_cart` on the geometry alone,
/// without moving it (one association at the finest level, no color term). Every peer's result
/// is checked with this, so that a failure means the same whichever method produced the pose;
/// ours' own verdict also counts the color term's information when it used it.
RegistrationResult evaluateToFrame(const RigView& source, const RigView& target,
                                   const Eigen::Isometry3d& T_map_cart_target,
                                   const Eigen::Isometry3d& T_map_cart,
                                   const IcpOptions& options);

/// Pose of `source` in the frame of `map`, associating each sample with its nearest map point.
RegistrationResult registerToMap(const RigView& source, const PointMap& map,
                                 const Eigen::Isometry3d& T_map_cart_init,
                                 const IcpOptions& options);

}  // namespace scanbench
