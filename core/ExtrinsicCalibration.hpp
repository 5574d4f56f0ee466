#pragma once
/// The rig's camera extrinsics (T_cart_cam) refined from a run itself, with Ceres.
///
/// Each camera registered on its own over a pair of rig frames measures its own motion A_c,
/// which is the rig's motion M seen through that camera's mount: A_c = X_c^-1 M X_c
/// (hand-eye). The cart rolls along its own x axis (a rail cart on its rails, a trailer on its
/// wheels), so M's translation lies along the cart's heading, and the wheel odometry gives its
/// length. On a straight track that observes each camera's pitch and yaw against the direction
/// of travel, to a small fraction of a milliradian over a few hundred pairs; the cart's own
/// rotations observe roll and the lever arms only as far as it rotates (a curve, pitching on
/// the track's irregularities); where the whole rig sits about the cart's x axis no motion
/// along it shows. What the run leaves open, or sees too weakly to improve on the nominal
/// calibration's stated uncertainty (the prior), stays at the nominal; each axis's posterior
/// std says which is which.
#include <Eigen/Core>
#include <Eigen/Geometry>
#include <functional>
#include <limits>
#include <optional>
#include <string>
#include <vector>

#include "core/OrganizedCloud.hpp"
#include "core/PoseGraph.hpp"
#include "core/Registration.hpp"

namespace scanbench {

class FrameSource;

/// One rig motion between two rig frames: the start of its estimate.
struct RigMotion {
  Eigen::Isometry3d T_cartI_cartJ = Eigen::Isometry3d::Identity();  ///< the later cart pose in the earlier
  double odometry_m = std::numeric_limits<double>::quiet_NaN();     ///< wheel odometry's distance; NaN: none
};

/// A camera's own registration over rig motion `motion`.
struct CameraMotion {
  int motion = 0;  ///< index into the rig motions
  int camera = 0;  ///< index into the extrinsics
  Eigen::Isometry3d T_camI_camJ = Eigen::Isometry3d::Identity();  ///< its later pose in its earlier
  Information6 information = Information6::Zero();  ///< of a right perturbation (omega, v) of it
};

/// The ground a camera sees in one rig frame, in its own axes: on a rail track the ties' tops,
/// which carry both rails and so lie level across the cart; on a road the road.
struct GroundPlane {
  int frame = 0;   ///< rig frame (planes of one frame lie at one height)
  int camera = 0;  ///< index into the extrinsics
  Eigen::Vector3d normal = Eigen::Vector3d::UnitZ();  ///< unit, pointing up (towards the camera)
  Eigen::Vector3d point = Eigen::Vector3d::Zero();    ///< the centroid of its points
  int points = 0;
};

struct ExtrinsicRefinementOptions {
  /// How far the nominal calibration may be off (std per axis): the prior that holds what the
  /// run does not observe.
  double prior_rotation_deg = 0.5;
  double prior_translation_mm = 5.0;
  /// The cart's motion between two rig frames off its heading (half-way between the two
  /// frames' headings), per metre between them, across and up: the track's curvature under the
  /// wheels, the suspension. The 20 m rail preset's truth shows none across and 0.75, 0.73 and
  /// 0.64 mm/m (rms) up over 5, 10 and 20 cm (README, "Extrinsics from the run"); the road
  /// trailer on its springs 0.25 across and 7.2 up over 16 cm (the scenario key's default for
  /// roads: 8 up). At least heading_sigma_floor_mm.
  double heading_sigma_mm_per_m = 1.0;
  double heading_vertical_sigma_mm_per_m = 1.0;
  double heading_sigma_floor_mm = 0.01;
  /// A cart that rolls moves its origin off the heading: plus this lever times the motion's
  /// roll (its start's, about the cart's x). A rail cart rolls about its low rail in a curve's
  /// transition; the 24 m curve preset's truth moves 0.4 mm vertically and 0.4-0.6 mm across
  /// per 0.57 mrad of roll, which unweighted biased each camera's pitch by 0.12 deg.
  double heading_roll_lever_m = 1.0;
  /// The odometry's distance: std fraction x distance + floor (loose, as the pipeline's).
  double odometry_sigma_fraction = 0.02;
  double odometry_sigma_floor_mm = 0.5;
  /// The ground's normal against the cart's z axis across the track, per observation (the ties'
  /// own tilt and wear, the fit), and the heights at which two cameras see it in one frame.
  /// (Along the track the ground is not used: a curve's transition twists it against the cart;
  /// on the 24 m curve preset it biased each camera's pitch by 0.05 deg.)
  double ground_sigma_deg = 0.2;
  double ground_height_sigma_mm = 2.0;
  double huber = 3.0;  ///< robust loss on the camera motions and ground planes, in standard deviations
  int max_iterations = 100;
  /// Observability-aware update: a direction of the corrections (whitened by the prior) whose
  /// information from the run is less than this many times the prior's is held at the nominal
  /// (15: the run cuts its std by less than 4 times), and the rest solved again. Without it such
  /// directions move by the run's noise, about as far as the nominal is off (the cameras' rolls
  /// against each other, seen only through the cart's pitching of a tenth of a milliradian a
  /// pair; the lever arms where the cart hardly rotates).
  double min_information_gain = 15.0;
  bool IsValid(std::string* error) const;
};

/// A camera's refined extrinsic. Axes: rotation about the cart's x, y, z (roll, pitch, yaw;
/// radians, applied on the cart side: R = Exp(correction) R_nominal), then position along them
/// (metres).
struct ExtrinsicEstimate {
  Eigen::Isometry3d T_cart_cam = Eigen::Isometry3d::Identity();
  Eigen::Matrix<double, 6, 1> correction = Eigen::Matrix<double, 6, 1>::Zero();  ///< from the nominal
  /// Posterior std per axis before the hold (NaN where it could not be computed); about the
  /// prior's where the run observes nothing.
  Eigen::Matrix<double, 6, 1> sigma = Eigen::Matrix<double, 6, 1>::Constant(std::numeric_limits<double>::quiet_NaN());
  int motions = 0;  ///< camera motions used
  /// How much of each axis the run observes (the part of it, whitened by the prior, outside
  /// the directions held at the nominal): 1 all of it, 0.5 for instance the height of a camera
  /// against another's but not the two's together, 0 none.
  Eigen::Matrix<double, 6, 1> observed = Eigen::Matrix<double, 6, 1>::Zero();
};

struct ExtrinsicRefinement {
  std::vector<ExtrinsicEstimate> cameras;
  int rig_motions = 0;
  int observed_directions = 0;  ///< of 6 per camera: those not held at the nominal
  double initial_cost = 0.0, final_cost = 0.0;
  int iterations = 0;
  bool converged = false;
};

/// Refines `nominal` (one T_cart_cam per camera) and the rig motions together: least squares
/// over every camera motion (whitened by its information, Huber), the heading and odometry of
/// every rig motion, the ground planes, and the prior on each camera's correction, from
/// `start` (one correction per camera; empty: zero). Throws std::invalid_argument on bad
/// options or a camera motion or plane naming no motion or camera.
ExtrinsicRefinement refineExtrinsics(const std::vector<Eigen::Isometry3d>& nominal,
                                     const std::vector<RigMotion>& motions,
                                     const std::vector<CameraMotion>& camera_motions,
                                     const ExtrinsicRefinementOptions& options,
                                     const std::vector<GroundPlane>& ground = {},
                                     const std::vector<Eigen::Matrix<double, 6, 1>>& start = {});

/// The ground in one camera's cloud: among its planar points whose normal (through the nominal
/// extrinsic `T_cart_cam`) lies within 15 deg of the cart's z axis and which lie at least
/// `min_depth_m` below the cart's origin (-0.05: up to 5 cm above it; a trailer's origin is on
/// the road, a rail cart's ties lie 0.18 m below its railhead-top origin and the railhead is
/// too narrow to be the densest layer), the densest 1 cm layer: a plane fitted to the points
/// within 1 cm of its middle, refitted twice to those within 4 mm of it. nullopt with fewer
/// than `min_points`.
std::optional<GroundPlane> findGroundPlane(const OrganizedCloud& cloud, const Eigen::Isometry3d& T_cart_cam,
                                           double min_depth_m = -0.05, int min_points = 1000);

/// Rig motions and each camera's own over a recording, for refineExtrinsics.
struct ExtrinsicCalibrationOptions {
  int gap = 2;   ///< rig frame i paired with i + gap
  int step = 1;  ///< every step-th rig frame opens a pair
  /// Each pair's first frame also gives each camera's ground plane (findGroundPlane), level
  /// across the cart: the roll that no motion along the track shows.
  bool ground_plane = true;
  /// Passes over the run: each registers the pairs from the last pass's extrinsics (the camera
  /// motions' starts and the joint registration depend on them: on the 24 m curve preset one
  /// pass left 0.06 deg of a 0.5 deg error in pitch and yaw, two 0.01), until no correction
  /// moves by more than the tolerances.
  int max_passes = 3;
  bool use_odometry = true;  ///< the wheel odometry's distance, where the source has it (else the last pair's motion)
  double pass_tolerance_deg = 0.005;
  double pass_tolerance_mm = 0.05;
  ExtrinsicRefinementOptions refine;
  bool IsValid(std::string* error) const;
};

struct ExtrinsicCalibrationResult {
  ExtrinsicRefinement refinement;
  int pairs = 0;                  ///< rig frame pairs registered (sharing a camera)
  int pairs_skipped = 0;          ///< pairs sharing no camera (cameras at their own rates)
  int pairs_failed = 0;           ///< the rig's joint registration failed: not used
  int camera_motions = 0;         ///< used (converged, or degenerate with the prior's directions)
  int camera_motions_failed = 0;  ///< not used
  int ground_planes = 0;          ///< ground planes found (ground_plane)
  int passes = 0;                 ///< over the run (the counts are the last pass's)
  bool settled = false;           ///< the last pass moved nothing beyond the tolerances
  double wall_ms = 0.0;           ///< the whole calibration's wall time (every pass, its I/O included)
};

/// Registers every pair (i, i + gap) of rig frames jointly (from the odometry's distance along
/// the cart's x, else the last pair's motion) and then each camera on its own from that (clouds
/// prepared with `normals`, registered with `icp`: the pipeline's own), and
/// refines the extrinsics from them (one camera is enough: its motion against the heading).
/// A pair registers the cameras both its frames hold. Throws InputError (naming no recording:
/// the caller does) when no pair can be used.
ExtrinsicCalibrationResult calibrateExtrinsics(const FrameSource& source, const ExtrinsicCalibrationOptions& options,
                                               const NormalOptions& normals, const IcpOptions& icp,
                                               const std::function<void(std::size_t, std::size_t)>& progress = {});

}  // namespace scanbench
