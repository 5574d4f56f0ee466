#pragma once
/// The processing of one run: pairwise registration chained into the map frame (the first
/// frame's cart frame, or the prior map's frame), optional localisation in a prior map, a voxel
/// map of the run, and change detection against the prior. Frames are streamed: one rig frame
/// and its predecessor are held at a time.
#include <functional>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "core/MapBatches.hpp"
#include "core/ChangeDetector.hpp"
#include "core/ExtrinsicCalibration.hpp"
#include "core/LodChangeDetector.hpp"
#include "core/FrameSource.hpp"
#include "core/PeerRegistration.hpp"
#include "core/PointMap.hpp"
#include "core/PoseGraph.hpp"
#include "core/PriorMap.hpp"
#include "core/Pose.hpp"
#include "core/Registration.hpp"
#include "core/RoadDistress.hpp"
#include "core/RoadProfile.hpp"

namespace scanbench {

struct PipelineOptions {
  NormalOptions normals;
  /// Frame-to-frame method. Whichever it is, its result is judged by `odometry`'s failure
  /// checks (evaluateToFrame); prior-map localisation is always ours (registerToMap).
  RegistrationMethod method = RegistrationMethod::kOurs;
  PeerOptions peer;              ///< the PCL and thesis methods' settings
  /// Frame-to-frame (projective association). The color term is on where the geometry is
  /// ill-conditioned: 0.5 m per unit of log intensity, about the geometric residual (2.25 mm
  /// RMS) over the texture's (0.0037), 0.61 m, on the 12 m class B road at 0.4 m/s, 5 FPS.
  IcpOptions odometry = [] {
    IcpOptions o;
    o.photometric.weight_m = 0.5;
    return o;
  }();
  /// Frame-to-prior-map (nearest neighbour), refining the odometry estimate: fewer samples.
  IcpOptions localisation = [] {
    IcpOptions o;
    o.sample_stride_px = {8, 4};
    o.max_correspondence_m = {0.015, 0.008};
    return o;
  }();
  double map_voxel_m = 0.005;
  /// The map's tiles are finished once every camera is farther from them than any point has
  /// yet lain from its camera, plus this margin (VoxelAccumulator::finishOutOfReach).
  double map_tile_margin_m = 1.0;
  int integrate_stride_px = 2;
  /// Along-track search for the first pair (no motion prior yet) and for the first frame in a
  /// prior map: offsets of the cart's x axis tried, in metres, best residual kept.
  double initial_search_m = 0.12;
  double initial_search_step_m = 0.02;
  double initial_search_fine_step_m = 0.004;  ///< where the color term decides (see searchAlongTrack)
  /// A pair whose inlier ratio stays below this shares no surface: bad input, not a failure to
  /// fall back from (InputError naming the frames).
  double min_overlap_ratio = 0.01;
  /// Global optimisation (`mapping.global: posegraph`): every frame is also registered to the
  /// `pose_graph_span - 1` frames before its predecessor (skip edges), and the poses are solved
  /// together with Ceres before the map is built from them. Off: the pairs are chained. The
  /// last `pose_graph_span` frames stay in memory. On the 20 m preset, edges to 2, 3, 4 frames
  /// back gave 0.77 mm ATE; to 2, 4, 8, 1.05 mm; to 2, 3, 4, 8, 1.04 mm (the long baselines'
  /// errors are not independent of the short ones'); 16 back no longer overlaps.
  bool pose_graph = false;
  int pose_graph_span = 4;
  /// A skip edge k frames back registers with the color term's texture blurred by
  /// odometry.photometric.blur_px x k^this (0: as consecutive pairs). The color term drifts
  /// over longer baselines with a fine texture: pose-graph ATE on the 12 m class B road 0.505,
  /// 0.288, 0.259, 0.220, 0.195 mm for 0, 0.5, 1, 1.5, 2 (chained 0.205); 100 m road 32.59 mm
  /// at 0, 6.52 at 2 (chained 4.69). Rail frames use the color term only with
  /// odometry.photometric.only_when_degenerate off, and then better at 0 (by k^2 its texture is
  /// gone from gap 4 on).
  double skip_edge_blur_exponent = 2.0;
  /// The color term takes each camera's lamp shading off its color (LampShading), estimated
  /// first from this many rig frames spread over the run, a pass of its own (0: none). A
  /// refinement of the extrinsics (refine_extrinsics) runs before it, without it.
  std::size_t lamp_shading_frames = 0;
  PoseGraphOptions graph;
  /// A pass over the run before registering it refines the cameras' extrinsics from their own
  /// motion (calibrateExtrinsics, with these options' normals and frame-to-frame ICP), and
  /// the run is processed with them: the source's calibration as measured by hand, corrected
  /// where the run observes it (on straight track each camera's pitch and yaw).
  bool refine_extrinsics = false;
  ExtrinsicCalibrationOptions extrinsics;
  /// Wheel odometry, where the source has it: the distance between frames sets the start's
  /// along-track motion (so the first pair needs no search) and, in the pose graph, adds an
  /// edge along the track with std odometry_sigma_fraction x distance + odometry_sigma_floor_m
  /// (loose: a wheel radius off by 0.5 % must not pull registration's scale).
  bool use_odometry = true;
  double odometry_sigma_fraction = 0.02;
  double odometry_sigma_floor_m = 5e-4;
  /// The IMU, where the source has one: the start's rotation between frames is the gyro's
  /// (integrated over the interval, less its bias) instead of the last pair's. The bias is
  /// learnt from the registrations: after each good pair it moves `imu_bias_gain` of the way
  /// to the bias that pair implies (its rotation against the gyro's, over the interval).
  bool use_imu = true;
  double imu_bias_gain = 0.1;
  /// In the pose graph, the IMU's accelerometer about each frame (but the first and last)
  /// holds the cart's roll and pitch to gravity (PoseGraph::addGravity), each mean weighted by
  /// its std from its samples' spread (ImuLog::specificForceAbout), at least
  /// `gravity_sigma_floor_mps2`. The spread takes the samples as independent; the means'
  /// errors are not (vibration, the bias's walk). On the 100 m rail survey floors of 1e-4,
  /// 3e-3 and 6e-3 m/s^2 (0.6 mrad) gave ATE 6.30, 6.27, 6.27 mm and RPE 0.107, 0.091, 0.079
  /// mm (0.081 without gravity): the floor keeps the accelerometer's noise out of each
  /// frame's pitch and leaves the long bends to it. Off by default: over 100 m of rail it
  /// takes the pose graph's ATE from 8.60 to 6.27 mm, but where the registrations hold pitch
  /// better than the accelerometer's wander it costs (the 10 m demo 0.27 -> 0.40 mm).
  bool use_gravity = false;
  double gravity_sigma_floor_mps2 = 6e-3;
  /// In the pose graph, the IMU's gyroscope between consecutive rig frames: its rates less the
  /// bias learnt while chaining, integrated over the interval (ImuLog::rotationBetween), as an
  /// edge on the two rotations with the rest of the bias solved for per interval
  /// (PoseGraph::addGyro; its walk is graph.gyro_bias_walk). `gyro_noise_density` is the
  /// unit's white noise (rad/s/sqrt(Hz), from its datasheet; the simulator's default): an
  /// interval of dt seconds has density x sqrt(dt) of angle noise per axis.
  bool use_gyro = false;
  double gyro_noise_density = 8.7e-5;
  /// In the pose graph, the registrations' systematic error by the number of frames an edge
  /// spans (gap -> twist, rad then m, in the later frame's cart frame as
  /// logTwist(T_true^-1 T_measured)), measured on a reference run against its truth
  /// (`experiment graph-oracle` writes it as registration_bias.json): each registration edge
  /// enters the graph less its gap's bias, T_measured expTwist(-bias). It holds for the rig,
  /// sensor, scene, speed and frame rate it was measured with. Empty: none; else every gap
  /// 1 .. pose_graph_span must be there.
  std::map<int, Eigen::Matrix<double, 6, 1>> registration_bias;
  /// Information (per unit, (rad, m)^-2) of the motion-prior edge that bridges a failed pair.
  double motion_prior_information = 1e2;
  ChangeDetectorOptions change;  ///< `thesis`: octree cells the map lacks
  LodChangeOptions lod;              ///< `ours`: distances beyond the level of detection
  std::string change_method = "thesis";  ///< thesis | ours
  bool detect_changes = true;    ///< with a prior map: compare the run with it (else localise only)
  /// The run is compared with the prior a batch of its finished map at a time (MapBatcher).
  MapBatchOptions batches;
  /// The prior's points this far beyond a batch's come along (surfaces around, the rays behind).
  double prior_margin_m = 0.5;
  /// A road: the wheel paths' profiles and their IRI (RoadProfileBuilder, the map's points kept
  /// along the cameras' tracks) and the distresses, found a batch of the map at a time. A
  /// cell's reference surface reaches (reference_blocks + 1.5) blocks and two Gaussian passes
  /// (3 sigma each) from it, 1.37 m by default: the context takes 1.5 m. The height grid is
  /// dense over a batch's (x, y) bounds: 1 M points a batch, about 90 MB of grid on a road
  /// along x.
  bool road_profile = false;
  RoadProfileOptions road;
  RoadDistressOptions distress;  ///< its cell_m is the map's voxel
  MapBatchOptions distress_batches = [] {
    MapBatchOptions o;
    o.batch_points = 1'000'000;
    o.context_m = 1.5;
    return o;
  }();
  /// Localisation reads the prior around the frame: its points' (x, y) bounds under the start
  /// pose, grown by the search along the track and `prior_reach_m` (what registration may
  /// move), must lie in the part read; else the part around them, grown by `prior_window_m`
  /// more, is read anew.
  double prior_reach_m = 0.2;
  double prior_window_m = 2.0;
  bool IsValid(std::string* error) const;
};

/// Registration outcome of one rig frame.
struct FrameRegistration {
  int index = 0;
  double t = 0.0;
  bool ok = true;           ///< false: failed, the pose came from the motion prior
  std::string failure;
  double inlier_ratio = 0.0;
  double rmse_m = 0.0;
  double min_information = 0.0;
  int iterations = 0;                   ///< ours: Gauss-Newton steps over all levels
  int photometric_correspondences = 0;  ///< ours' color term (see RegistrationResult)
  double photometric_rmse_m = 0.0;
  /// Localised in the prior map in only some directions: how many the map's geometry left
  /// open (a road: along, across, yaw). The first frame then keeps the map's fix with those
  /// directions at the map's origin; later frames keep their pair's pose. 0: fully, or not.
  int map_open_directions = 0;
  double registration_ms = 0.0;   ///< frame in (prepared clouds included) to pose out
};

struct RunResult {
  Trajectory cart;                           ///< T_map_cart per rig frame (time of camera 0)
  std::vector<Trajectory> cameras;           ///< T_map_camN per camera frame
  std::vector<FrameRegistration> frames;
  /// The run's voxel map (empty when streamed). Compared with a prior, in the batches' order:
  /// each batch's points by cell.
  std::vector<MapPoint> map;
  std::size_t map_points = 0;                ///< its points (also when streamed)
  /// Voxels the map holds twice: the cart came back to a place whose tile it had finished.
  std::size_t map_reopened_voxels = 0;
  std::vector<Detection> detections;         ///< changes against the prior (if any)
  ChangeDetectorStats change_stats;          ///< thesis change detection
  LodChangeStats lod_stats;                  ///< ours (counts summed over batches; noise, spread and LoD their mean by voxels compared)
  std::size_t change_batches = 0;            ///< batches compared with the prior
  std::size_t change_peak_points = 0;        ///< the most of the run's points held for them at once
  std::size_t change_truncated = 0;          ///< detections reaching their batch's context edge (MapBatcher::truncated)
  std::size_t change_deferred = 0;           ///< cells searched again with the next batch (MapBatcher::deferredCells)
  std::size_t prior_loads = 0;               ///< parts of the prior read for localisation
  std::optional<RoadProfiles> profiles;      ///< road_profile
  RoadDistressStats distress;                ///< road_profile (summed over batches; the residual their RMS)
  std::size_t distress_batches = 0;
  std::size_t distress_truncated = 0;
  std::size_t distress_deferred = 0;
  std::size_t profile_points = 0;            ///< the map's points kept for the profiles
  int failed_frames = 0;
  int map_partial_frames = 0;                ///< see FrameRegistration::map_open_directions
  PoseGraphSummary graph;                    ///< pose graph only
  /// refine_extrinsics: the refinement; the run was processed with its extrinsics.
  std::optional<ExtrinsicCalibrationResult> extrinsics;
  int skip_edges = 0;                        ///< pose graph: skip registrations used
  int skip_edges_failed = 0;                 ///< ... and dropped by the failure checks
  int odometry_edges = 0;                    ///< pose graph: wheel odometry edges
  int gravity_edges = 0;                     ///< pose graph: accelerometer (gravity) edges
  int gyro_edges = 0;                        ///< pose graph: gyroscope edges
  bool used_odometry = false;                ///< the start of each pair came from the odometry
  bool used_imu = false;                     ///< ... and its rotation from the IMU
  Eigen::Vector3d gyro_bias = Eigen::Vector3d::Zero();  ///< the gyro bias learnt (rad/s, cart axes)
  double registration_ms_per_frame = 0.0;    ///< registration only (no I/O, no mapping): mean
  double registration_ms_median = 0.0;       ///< over the frames after the first
};

using ProgressCallback = std::function<void(std::size_t done, std::size_t total)>;
/// Takes the map's points as its tiles are finished, or compared with a prior as its batches
/// are (the order RunResult::map would hold them).
using MapSink = std::function<void(const std::vector<MapPoint>& points)>;
/// Compared with a prior: takes each batch's own points and everything the batch found (its
/// context's detections too: the points they cover to colour), batch by batch.
using ChangeSink = std::function<void(const std::vector<MapPoint>& points, const std::vector<Detection>& found)>;
/// With the pose graph: takes the graph as built, just before it is optimised (its poses the
/// chained ones), e.g. to write it out (PoseGraph::writeG2o).
using PoseGraphSink = std::function<void(const PoseGraph& graph)>;

/// Processes a run. With `prior`, the run is localised in the prior map (read around each
/// frame) and, with detect_changes, compared with it batch by batch as its map is finished.
/// With `map_sink` (or, compared, `change_sink`), the map's points go there as they are
/// finished and RunResult::map stays empty: a long run's map is never held whole.
/// Throws InputError for an empty frame or a frame that shares nothing with its predecessor
/// (or, the first one, with the prior map); other registration failures fall back to the motion
/// prior and are flagged in the result.
RunResult processRun(const FrameSource& source, const PipelineOptions& options,
                     const PriorMap* prior = nullptr, const ProgressCallback& progress = {},
                     const MapSink& map_sink = {}, const ChangeSink& change_sink = {},
                     const PoseGraphSink& graph_sink = {});

/// Each camera's lamp shading (CameraCalibration::lamp_shading) from up to `frames` rig frames
/// of `source` spread evenly over it (`progress` after each frame read).
void estimateLampShading(const FrameSource& source, RigCalibration& calibration, std::size_t frames,
                         const ProgressCallback& progress = {});

/// Prepares a rig frame for registration (organised clouds with normals).
RigView makeRigView(const RigFrame& frame, const RigCalibration& calibration,
                    const NormalOptions& normals);

}  // namespace scanbench
