#pragma once
/// The `scanbench` subcommands (shared/DESIGN.md "The command line"). Each writes its output
/// into a temporary directory that is renamed into place only when complete.
#include <cstdint>
#include <limits>
#include <string>
#include <vector>

#include "bench/RegistrationBias.hpp"
#include "core/Pipeline.hpp"

namespace scanbench {

struct RunArgs {
  std::string scenario;
  std::string out;
  std::vector<std::string> sets;
};
struct SimulateArgs {
  std::string scenario;
  std::string out;
  std::vector<std::string> sets;
  std::string run = "inspection";  ///< survey | inspection
  bool vehicle_only = false;       ///< cart/ streams and truth only
  std::string format = "tum";      ///< tum | rosbag (DIR/run.bag beside the truth files)
  std::string depth_encoding;  ///< rosbag: 16UC1 (mm, the default) | 32FC1 (m); none for a TUM dataset
};
struct ConvertArgs {
  std::string input;               ///< a bag, or a directory of bags
  std::string out;
  std::string calibration;
  double depth_scale = 0;          ///< 0: the bag's own (16UC1: mm)
};
struct ProcessArgs {
  std::string dataset;
  std::string out;
  std::string prior_map;
  std::string method = "ours";      ///< registration.method names
  std::string mapping = "chain";    ///< chain | posegraph
  int posegraph_span = 4;           ///< skip edges to 2 .. this many frames back
  double skip_edge_blur_exponent = PipelineOptions{}.skip_edge_blur_exponent;  ///< see PipelineOptions
  bool no_odometry = false;         ///< ignore cart/odometry.txt
  bool no_imu = false;              ///< ignore cart/imu.txt
  bool gravity = false;             ///< pose graph: accelerometer (gravity) edges
  bool gyro = false;                ///< pose graph: gyroscope edges
  /// PipelineOptions::gravity_sigma_floor_mps2; NaN: the core's default.
  double gravity_sigma_floor = std::numeric_limits<double>::quiet_NaN();
  /// PoseGraphOptions::accel_bias_walk; NaN: the core's default.
  double accel_bias_walk = std::numeric_limits<double>::quiet_NaN();
  /// PipelineOptions::gyro_noise_density and PoseGraphOptions::gyro_bias_walk (the unit's
  /// datasheet); NaN: the core's defaults (the simulator's MEMS unit).
  double gyro_noise_density = std::numeric_limits<double>::quiet_NaN();
  double gyro_bias_walk = std::numeric_limits<double>::quiet_NaN();
  /// PoseGraphOptions::edge_pitch_bias_sigma_rad, in urad; NaN: the core's default.
  double edge_pitch_bias_urad = std::numeric_limits<double>::quiet_NaN();
  /// PipelineOptions::registration_bias from these files (experiment graph-oracle's
  /// registration_bias.json; several pooled); empty: none.
  std::vector<std::string> registration_bias;
  /// The bias's components taken off (of kRegistrationBiasAxes, the cart's axes); the rest are left.
  std::vector<std::string> registration_bias_axes = kRegistrationBiasAxes;
  double rig_tolerance_ms = kRigToleranceS * 1e3;  ///< SourceOptions::rig_tolerance_s
  /// ours' color term (IcpOptions::photometric.weight_m, in mm); NaN: the core's default.
  double photometric_weight_mm = std::numeric_limits<double>::quiet_NaN();
  /// ours' color term on every pair, not only where the geometry is ill-conditioned
  /// (PhotometricOptions::only_when_degenerate off).
  bool photometric_always = false;
  int lamp_shading_frames = 0;      ///< PipelineOptions::lamp_shading_frames
  int photometric_highpass_px = PhotometricOptions{}.highpass_radius_px;  ///< PhotometricOptions::highpass_radius_px
  bool subpixel_target = false;     ///< ours: IcpOptions::subpixel_target
  bool refine_extrinsics = false;   ///< PipelineOptions::refine_extrinsics (the prior's std: the core's default)
  /// ours: NormalOptions::max_plane_residual_m, in mm; NaN: the core's default.
  double max_plane_residual_mm = std::numeric_limits<double>::quiet_NaN();
  bool plane_points = false;        ///< ours: NormalOptions::plane_points
  bool undistorted_grid = false;    ///< NormalOptions::undistorted_grid
  /// ours: the finest level's correspondence gate (IcpOptions::max_correspondence_m), in mm;
  /// NaN: the core's default.
  double finest_gate_mm = std::numeric_limits<double>::quiet_NaN();
  bool road_profile = false;        ///< wheel-path profiles and IRI (road_profile.csv)
  std::string inspection = "thesis"; ///< change detection against the prior: thesis | ours
  // A recording's own files may not say everything (a plain TUM directory, a bag):
  std::string calibration;          ///< calibration.yaml, camera_info YAML or iai_kinect2 folder
  std::vector<double> intrinsics;   ///< fx fy cx cy
  double depth_scale = 0;           ///< 16-bit depth units per metre; 0: the recording's own
  std::string truth;                ///< TUM trajectory of camera 0: trajectory metrics in report.json
};
struct ScoreArgs {
  std::string dir;
  std::string truth;
  double tolerance_m = 0.05;
};

struct SceneArgs {
  std::string scenario;
  std::string export_ply;
  std::string top_view_png;        ///< default: the PLY's name with .png
  std::string truth_dir;           ///< if set: defects.json, world.json (road_profile.csv)
  std::vector<std::string> sets;
  std::string run = "inspection";  ///< survey (no defects) | inspection
};

/// The thesis's map-reliability study (sec. 5.1.1): `runs` survey runs of one track with fresh
/// sensor noise each (sensor.noise_seed 1..runs), each mapped with the scenario's pipeline; per
/// run, rail, railhead section (left, centre, right third) and 2 m segment, the std of the map's
/// deviations from the true railhead surface. Writes DIR/railhead_reliability.csv
/// (run,rail,section,x0_m,points,mean_mm,std_mm), DIR/summary.json and DIR/railhead_reliability.png.
struct RailheadReliabilityArgs {
  std::string scenario = "scenes/rail_railhead_20m.yaml";
  std::string out;
  int runs = 10;
  double segment_m = 2.0;
  std::vector<std::string> sets;
};
int commandRailheadReliability(const RailheadReliabilityArgs& args);
struct ErrorAccumulationArgs {
  std::string scenario = "scenes/rail_demo.yaml";
  std::string out;
  std::vector<std::string> methods = {"ours", "thesis"};
  std::vector<std::string> sets;
};
struct RoadRoughnessArgs {
  std::string scenario = "scenes/road_roughness_30m.yaml";
  std::string out;
  std::vector<std::string> classes = {"A", "B", "C"};
  std::vector<std::string> sets;
};
/// The thesis's fig. 6.7: the road's reference plane, its wheel-path profiles and their IRI,
/// per ISO 8608 class, each measured from a simulated survey and scored against the true road.
int commandRoadRoughness(const RoadRoughnessArgs& args);
struct MeshesArgs {
  std::string scenario = "scenes/rail_railhead_20m.yaml";
  std::string out;
  std::vector<std::string> sets;
};
/// The thesis's figs. 5.6 / 6.9: a survey's map as height-field meshes at 50 cm (all of it),
/// 1 cm (its first 10 m) and 1 mm (1 m in its middle, re-integrated from the frames there at a
/// 1 mm voxel), each written as PLY and a height image, and scored against the true surface.
int commandMeshes(const MeshesArgs& args);

/// Each frame pair of a recording with ground truth registered by ours from its true relative
/// pose: where the registration's minimum lies from the truth, per axis of the target's cart
/// frame. The mean over many pairs is the per-pair bias that chaining (and a pose graph whose
/// edges share it) turns into drift; its standard error says how well it is known.
struct PairBiasArgs {
  std::string dataset;
  std::string out;
  int step = 4;                        ///< every step-th frame opens a pair
  std::vector<int> gaps = {1, 2, 4};   ///< pair frame i with frame i + gap (the pose graph's spans)
  bool subpixel_target = false;
  bool plane_points = false;           ///< NormalOptions::plane_points
  bool undistorted_grid = false;       ///< NormalOptions::undistorted_grid
  int camera = -1;                     ///< register this camera alone (-1: the rig jointly)
  /// Unless empty, each pair's source frame comes from this recording (the same world and cart,
  /// other noise draws: `sensor.noise_seed`), so that a gap of 0 pairs two draws of one pose:
  /// the bias the noise alone gives, with no baseline.
  std::string source_dataset;
  /// In place of the defaults (NormalOptions::max_plane_residual_m, the finest level's
  /// correspondence gate) unless NaN: which windows and correspondences bias the minimum.
  double max_plane_residual_mm = std::numeric_limits<double>::quiet_NaN();
  double finest_gate_mm = std::numeric_limits<double>::quiet_NaN();
  bool photometric_always = false;     ///< the color term on every pair (ProcessArgs)
  int lamp_shading_frames = 0;         ///< PipelineOptions::lamp_shading_frames
  int photometric_highpass_px = PhotometricOptions{}.highpass_radius_px;  ///< PhotometricOptions::highpass_radius_px
};
int commandPairBias(const PairBiasArgs& args);

/// What the pose graph makes of a survey when its registration edges are replaced from the
/// truth: `measured` (as they are), `debiased` (each edge's error less the mean error of the
/// edges of its length: the noise and its correlations kept, the bias gone), `bias` (each edge
/// off by its length's mean error alone), `noise` (independent draws of each length's error
/// covariance), `truth` (exact). The wheel, gravity and gyro edges stay as measured. Writes
/// DIR/MODE/camN/trajectory.txt and DIR/graph_oracle.json (each length's mean error and std,
/// each mode's ATE and its split along, across and up); needs cart/groundtruth.txt.
struct GraphOracleArgs {
  ProcessArgs process;  ///< the dataset, --out and process's options; the mapping is the pose graph
  std::vector<std::string> modes = {"measured", "debiased", "bias", "noise", "truth"};
  std::uint64_t seed = 1;  ///< the `noise` mode's draws
};
int commandGraphOracle(const GraphOracleArgs& args);

/// The rig's camera extrinsics refined from a recording's own motion (core/ExtrinsicCalibration):
/// writes DIR/calibration.yaml (the recording's calibration with the refined extrinsics, for
/// `process --calibration`) and DIR/extrinsics.json (per camera the nominal and refined
/// extrinsic, the correction and its std per axis, and, where the recording has ground truth
/// (cart/groundtruth.txt and camN/groundtruth.txt), the error before and after).
struct CalibrateExtrinsicsArgs {
  std::string dataset;
  std::string out;
  std::string calibration;   ///< in place of the recording's own (as `process --calibration`)
  int gap = 2;               ///< rig frame i paired with i + gap
  int step = 1;              ///< every step-th rig frame opens a pair
  double prior_deg = 0.5;    ///< the nominal calibration's uncertainty per axis (a rig measured by hand)
  double prior_mm = 5.0;
  double heading_sigma_mm_per_m = 1.0;  ///< the cart's motion off its heading, across, per metre between the frames
  double heading_vertical_sigma_mm_per_m = 1.0;  ///< ... and up (a road trailer: 8)
  bool no_ground_plane = false;  ///< ExtrinsicCalibrationOptions::ground_plane off
};
int commandCalibrateExtrinsics(const CalibrateExtrinsicsArgs& args);

/// The thesis's fig. 5.5: the error of each pair and how it accumulates along the run, chained
/// and after the pose graph, per registration method, on one simulated survey run.
int commandErrorAccumulation(const ErrorAccumulationArgs& args);

int commandRun(const RunArgs& args);
int commandScene(const SceneArgs& args);
int commandSimulate(const SimulateArgs& args);
int commandProcess(const ProcessArgs& args);
int commandConvert(const ConvertArgs& args);
int commandScore(const ScoreArgs& args);

}  // namespace scanbench
