// scanbench: simulate, process and score RGB-D rail inspection runs (shared/DESIGN.md).
#include <CLI/CLI.hpp>
#include <cstdio>
#include <optional>
#include <tbb/global_control.h>
#include <exception>
#include <iostream>

#include "bench/Commands.hpp"
#include "bench/Experiments.hpp"
#include "bench/Sweep.hpp"
#include "capture/Freenect2Recorder.hpp"
#include "core/Error.hpp"
#include "core/PeerRegistration.hpp"

namespace {

/// Ours' color term's options, which `process`, `experiment graph-oracle` and `experiment
/// pair-bias` share.
void addColorOptions(CLI::App* c, bool& always, int& lamp_shading_frames, int& highpass_px) {
  c->add_flag("--photometric-always", always,
              "ours: the color term on every pair, not only where the geometry leaves a direction open");
  c->add_option("--lamp-shading-frames", lamp_shading_frames,
                "ours' color term: each camera's lamp shading taken off, estimated from this many frames (0: none)")
      ->check(CLI::Range(0, 1000000));
  c->add_option("--photometric-highpass-px", highpass_px,
                "ours' color term: radius of the local mean the texture is taken against, pixels (2)")
      ->check(CLI::Range(1, 64));
}

/// The registration and pose-graph options `process` and `experiment graph-oracle` share.
void addRegistrationOptions(CLI::App* c, scanbench::ProcessArgs& a) {
  using CLI::Range;
  c->add_option("--posegraph-span", a.posegraph_span, "pose graph: skip edges to 2 .. N frames back")->check(Range(1, 32));
  c->add_flag("--subpixel-target", a.subpixel_target,
              "ours: the target's point and normal interpolated where a source point projects (not its nearest pixel's)");
  c->add_flag("--plane-points", a.plane_points,
              "ours: each point registered where its pixel's ray meets its window's plane (the noise averaged)");
  c->add_option("--max-plane-residual-mm", a.max_plane_residual_mm,
                "ours: the points registered lie on windows within this RMS of their plane (2.5)")
      ->check(Range(0.05, 50.0));
  c->add_option("--finest-gate-mm", a.finest_gate_mm, "ours: the finest level's correspondence gate (default 8)")
      ->check(Range(0.05, 100.0));
  c->add_flag("--undistorted-grid", a.undistorted_grid,
              "ours: each frame's points laid out on its undistorted pinhole's grid (the windows alike across the image)");
  c->add_flag("--no-odometry", a.no_odometry, "ignore the dataset's wheel odometry (cart/odometry.txt)");
  c->add_flag("--no-imu", a.no_imu, "ignore the dataset's IMU (cart/imu.txt) for the start's rotation");
  c->add_flag("--gravity", a.gravity, "pose graph: the accelerometer (cart/imu.txt) holds roll and pitch to gravity");
  c->add_flag("--gyro", a.gyro, "pose graph: the gyroscope (cart/imu.txt) between consecutive frames, its bias solved for");
  c->add_option("--gravity-sigma-floor", a.gravity_sigma_floor,
                "pose graph: the least std of an accelerometer mean, m/s^2 (0.006)")
      ->check(Range(1e-9, 10.0));
  c->add_option("--edge-pitch-bias-urad", a.edge_pitch_bias_urad,
                "pose graph, --gravity: each edge length's pitch bias solved for, with this prior std (urad; 0: none)")
      ->check(Range(0.0, 1e4));
  c->add_option("--accel-bias-walk", a.accel_bias_walk,
                "pose graph, --gravity: the accelerometer's bias walk along the cart, m/s^2/sqrt(s) (0: a constant tilt)")
      ->check(Range(0.0, 1.0));
  c->add_option("--gyro-noise-density", a.gyro_noise_density,
                "pose graph, --gyro: the gyroscope's white noise, rad/s/sqrt(Hz) (8.7e-5, the simulator's)")
      ->check(Range(1e-9, 1.0));
  c->add_option("--gyro-bias-walk", a.gyro_bias_walk,
                "pose graph, --gyro: the gyroscope's bias walk, rad/s/sqrt(s) (2e-5, the simulator's)")
      ->check(Range(1e-12, 1.0));
  c->add_option("--skip-edge-blur-exponent", a.skip_edge_blur_exponent,
                "pose graph, ours' color term: a skip edge k frames back blurs the texture by k^E (2; 0: not more)")
      ->check(Range(0.0, 3.0));
  c->add_option("--photometric-weight-mm", a.photometric_weight_mm,
                "ours: mm of point-to-plane residual one unit of log-intensity texture counts as (0: no color term)")
      ->check(Range(0.0, 1000.0));
  addColorOptions(c, a.photometric_always, a.lamp_shading_frames, a.photometric_highpass_px);
  c->add_option("--registration-bias", a.registration_bias,
                "pose graph: each registration edge less its gap's bias, measured on reference runs "
                "(experiment graph-oracle's registration_bias.json; several files pooled)");
  c->add_option("--registration-bias-axes", a.registration_bias_axes,
                "with --registration-bias: the components taken off, of roll pitch yaw x y z (all)")
      ->check(CLI::IsMember(scanbench::kRegistrationBiasAxes));
}

}  // namespace

int main(int argc, char** argv) {
  using namespace scanbench;
  CLI::App app{"scanbench: RGB-D rail and road inspection, simulated and scored"};
  app.require_subcommand(1);
  int threads = 0;
  app.add_option("--threads", threads, "worker threads (default: one per core); results do not depend on it")
      ->check(CLI::Range(1, 1024));

  RunArgs run;
  auto* c_run = app.add_subcommand("run", "simulate a survey and an inspection run, process, score");
  c_run->add_option("scenario", run.scenario, "scenario YAML")->required();
  c_run->add_option("--out", run.out, "output directory")->required();
  c_run->add_option("--set", run.sets, "override a scenario key: key=value (value read as YAML)");

  SimulateArgs sim;
  auto* c_sim = app.add_subcommand("simulate", "write a simulated dataset only");
  c_sim->add_option("scenario", sim.scenario, "scenario YAML")->required();
  c_sim->add_option("--out", sim.out, "dataset directory")->required();
  c_sim->add_option("--set", sim.sets, "override a scenario key: key=value");
  c_sim->add_option("--run", sim.run, "which run: survey (no defects) or inspection")
      ->check(CLI::IsMember({"survey", "inspection"}));
  c_sim->add_flag("--vehicle-only", sim.vehicle_only,
                  "simulate the vehicle alone: cart/ streams (truth, IMU, encoders) and truth/, no camera frames");
  c_sim->add_option("--format", sim.format, "frames as a TUM RGB-D dataset or a ROS bag (DIR/run.bag)")
      ->check(CLI::IsMember({"tum", "rosbag"}));
  c_sim->add_option("--depth-encoding", sim.depth_encoding, "with --format rosbag: 16UC1 (mm, as kinect2_bridge; the default) or 32FC1 (m)")
      ->check(CLI::IsMember({"16UC1", "32FC1"}));

  ProcessArgs proc;
  auto* c_proc = app.add_subcommand("process", "run the core on a dataset (simulated or real)");
  c_proc->add_option("dataset", proc.dataset,
                     "recording: dataset directory (this project's or plain TUM RGB-D), ROS bag, or directory of bags")
      ->required();
  c_proc->add_option("--out", proc.out, "output directory")->required();
  c_proc->add_option("--prior-map", proc.prior_map, "prior map (PLY with normals) to localise in and compare with");
  c_proc->add_option("--method", proc.method, "registration method")
      ->check(CLI::IsMember(scanbench::registrationMethodNames()));
  c_proc->add_option("--mapping", proc.mapping, "chain the pairs or solve a pose graph")
      ->check(CLI::IsMember({"chain", "posegraph"}));
  addRegistrationOptions(c_proc, proc);
  c_proc->add_flag("--refine-extrinsics", proc.refine_extrinsics,
                   "refine the cameras' extrinsics from the run's own motion first, and process with them");
  c_proc->add_option("--rig-tolerance-ms", proc.rig_tolerance_ms,
                     "cameras' frames this close in time (cart clock) make one rig frame (20)")
      ->check(CLI::Range(0.0, 1000.0));
  c_proc->add_option("--inspection", proc.inspection, "change detection against the prior map")
      ->check(CLI::IsMember({"thesis", "ours"}));
  c_proc->add_flag("--road-profile", proc.road_profile,
                   "road: the wheel-path profiles under the down-looking cameras (road_profile.csv) and their IRI");
  c_proc->add_option("--calibration", proc.calibration,
                     "calibration.yaml, a ROS camera_info YAML, or an iai_kinect2 calibration folder");
  c_proc->add_option("--intrinsics", proc.intrinsics, "depth camera fx,fy,cx,cy (pinhole; size from the frames)")
      ->delimiter(',')->expected(4);
  c_proc->add_option("--depth-scale", proc.depth_scale, "16-bit depth units per metre (TUM 5000, mm 1000)")
      ->check(CLI::PositiveNumber);
  c_proc->add_option("--truth", proc.truth, "ground truth of camera 0 (TUM trajectory): metrics in report.json");

  ConvertArgs conv;
  auto* c_conv = app.add_subcommand("convert", "turn a ROS bag (or a directory of bags) into a TUM RGB-D dataset");
  c_conv->add_option("bag", conv.input, "bag file or directory of bags")->required();
  c_conv->add_option("--out", conv.out, "dataset directory")->required();
  c_conv->add_option("--calibration", conv.calibration,
                     "calibration.yaml, a ROS camera_info YAML, or an iai_kinect2 calibration folder");
  c_conv->add_option("--depth-scale", conv.depth_scale, "16UC1 depth units per metre (default: mm, 1000)")
      ->check(CLI::PositiveNumber);

  SceneArgs scene;
  auto* c_scene = app.add_subcommand("scene", "build a scenario's world and export it (PLY + top view PNG)");
  c_scene->add_option("scenario", scene.scenario, "scenario YAML")->required();
  c_scene->add_option("--export", scene.export_ply, "world mesh as binary PLY")->required();
  c_scene->add_option("--top-view", scene.top_view_png, "top view PNG (default: beside the PLY)");
  c_scene->add_option("--set", scene.sets, "override a scenario key: key=value");
  c_scene->add_option("--truth", scene.truth_dir, "write the truth files into this directory");
  c_scene->add_option("--run", scene.run, "survey (no defects) or inspection (default)")
      ->check(CLI::IsMember({"survey", "inspection"}));

  SweepArgs sweep;
  auto* c_sweep = app.add_subcommand("sweep", "run a scenario over a grid of keys' values: DIR/results.csv, one row per case");
  c_sweep->add_option("sweep", sweep.sweep, "sweep YAML: base, set, axes")->required();
  c_sweep->add_option("--out", sweep.out, "output directory (an interrupted sweep continues where it stopped)")->required();
  c_sweep->add_option("--jobs", sweep.jobs, "cases at once (default: one per core)")->check(CLI::Range(1, 1024));
  c_sweep->add_option("--case", sweep.case_index, "run only this case (0-based; what each Slurm array task does)")
      ->check(CLI::Range(0, 63));
  c_sweep->add_flag("--emit-slurm", sweep.emit_slurm, "write DIR/sweep.sbatch (one array task per case) and stop");
  c_sweep->add_flag("--slurm", sweep.slurm, "submit DIR/sweep.sbatch with sbatch --wait, then assemble results.csv");

  RecordOptions record;
  auto* c_record = app.add_subcommand(
      "record", std::string("record a live Kinect v2 as a dataset (libfreenect2") +
                    (haveFreenect2() ? ")" : "; not in this build)"));
  c_record->add_option("--out", record.out, "dataset directory")->required();
  c_record->add_option("--serial", record.serial, "device serial (default: the first found)");
  c_record->add_option("--pipeline", record.pipeline, "depth decoding: cpu, opengl, opencl, cuda")
      ->check(CLI::IsMember({"cpu", "opengl", "opencl", "cuda"}));
  c_record->add_option("--fps", record.fps, "frames kept per second (the device runs at 30)")->check(CLI::Range(0.1, 30.0));
  c_record->add_option("--frames", record.max_frames, "stop after this many frames");
  c_record->add_option("--seconds", record.max_seconds, "stop after this long")->check(CLI::NonNegativeNumber);

  ScoreArgs score;
  auto* c_score = app.add_subcommand("score", "score a process output against a dataset's truth");
  c_score->add_option("dir", score.dir, "output directory of process or run")->required();
  c_score->add_option("--truth", score.truth, "dataset with ground truth")->required();
  c_score->add_option("--tolerance", score.tolerance_m, "defect match distance (m)");

  auto* c_exp = app.add_subcommand("experiment", "validation studies of the simulator");
  c_exp->require_subcommand(1);
  DepthPrecisionArgs precision;
  auto* c_precision = c_exp->add_subcommand(
      "depth-precision", "the thesis's flat-plate study: std of the centre pixel at 0.6-1.0 m (CSV + PNG)");
  c_precision->add_option("--out", precision.out, "output directory")->required();
  c_precision->add_option("--frames", precision.frames, "frames per distance (450)");
  c_precision->add_option("--distances", precision.distances_m, "plate distances in m (0.6 0.7 0.8 0.9 1.0)");
  c_precision->add_option("--model", precision.model, "sensor model")->check(CLI::IsMember({"tof", "gaussian"}));
  c_precision->add_flag("--keep-frames", precision.keep_frames, "also write each distance's frames (TUM layout)");

  DepthSpeedArgs speed;
  auto* c_speed = c_exp->add_subcommand(
      "depth-speed", "depth error from motion during capture against speed (CSV)");
  c_speed->add_option("--out", speed.out, "output directory")->required();
  c_speed->add_option("--speeds", speed.speeds_mps, "camera speeds in m/s (0 0.1 0.25 0.5 1 1.5 2)");
  c_speed->add_option("--angle", speed.angle_deg, "plate turned this far from square to the camera (40)");

  RailheadReliabilityArgs railhead;
  auto* c_railhead = c_exp->add_subcommand(
      "railhead-reliability", "the thesis's map reliability: railhead deviations over repeated runs (CSV + PNG)");
  c_railhead->add_option("--out", railhead.out, "output directory")->required();
  c_railhead->add_option("--scenario", railhead.scenario, "rail scenario (scenes/rail_railhead_20m.yaml)");
  c_railhead->add_option("--runs", railhead.runs, "repeated runs (10)");
  c_railhead->add_option("--segment", railhead.segment_m, "segment length in m (2)");
  c_railhead->add_option("--set", railhead.sets, "override a scenario key: key=value");

  ErrorAccumulationArgs accumulation;
  auto* c_accumulation = c_exp->add_subcommand(
      "error-accumulation", "the thesis's fig. 5.5: each pair's error and its accumulation, chained and pose graph (CSV + SVG)");
  c_accumulation->add_option("--out", accumulation.out, "output directory")->required();
  c_accumulation->add_option("--scenario", accumulation.scenario, "rail scenario (scenes/rail_demo.yaml)");
  c_accumulation->add_option("--methods", accumulation.methods, "registration methods (ours thesis)");
  c_accumulation->add_option("--set", accumulation.sets, "override a scenario key: key=value");

  PairBiasArgs bias;
  auto* c_bias = c_exp->add_subcommand(
      "pair-bias", "each frame pair registered from its true pose: the per-pair bias per axis (CSV + JSON)");
  c_bias->add_option("dataset", bias.dataset, "a recording with ground truth (camN/groundtruth.txt)")->required();
  c_bias->add_option("--out", bias.out, "output directory")->required();
  c_bias->add_option("--step", bias.step, "every N-th frame opens a pair (4)");
  c_bias->add_option("--gaps", bias.gaps, "pair frame i with frame i + gap (1 2 4; negative: with an earlier frame, the pair backwards)");
  c_bias->add_option("--source", bias.source_dataset,
                     "each pair's source frame from this recording (other noise draws of the same run; allows gap 0)");
  c_bias->add_flag("--plane-points", bias.plane_points, "each point registered where its ray meets its window's plane");
  c_bias->add_flag("--undistorted-grid", bias.undistorted_grid, "each frame's points laid out on its undistorted pinhole's grid");
  c_bias->add_flag("--subpixel-target", bias.subpixel_target, "the target interpolated where each point projects");
  c_bias->add_option("--camera", bias.camera, "register this camera alone (default: the rig jointly)")
      ->check(CLI::Range(0, 63));
  c_bias->add_option("--max-plane-residual-mm", bias.max_plane_residual_mm,
                     "planar windows: RMS off their plane at most this (default 2.5)")
      ->check(CLI::Range(0.05, 50.0));
  c_bias->add_option("--finest-gate-mm", bias.finest_gate_mm, "the finest level's correspondence gate (default 8)")
      ->check(CLI::Range(0.05, 100.0));
  addColorOptions(c_bias, bias.photometric_always, bias.lamp_shading_frames, bias.photometric_highpass_px);

  GraphOracleArgs oracle;
  auto* c_oracle = c_exp->add_subcommand(
      "graph-oracle", "the pose graph with its registration edges replaced from the truth: bias against noise");
  c_oracle->add_option("dataset", oracle.process.dataset, "a simulated recording (cart/groundtruth.txt)")->required();
  c_oracle->add_option("--out", oracle.process.out, "output directory")->required();
  c_oracle->add_option("--modes", oracle.modes, "measured debiased bias noise truth (all)");
  c_oracle->add_option("--seed", oracle.seed, "the noise mode's draws (1)");
  addRegistrationOptions(c_oracle, oracle.process);

  MeshesArgs meshes;
  auto* c_meshes = c_exp->add_subcommand(
      "meshes", "the thesis's figs. 5.6 / 6.9: height-field meshes at 50 cm, 1 cm and 1 mm (PLY + PNG + CSV)");
  c_meshes->add_option("--out", meshes.out, "output directory")->required();
  c_meshes->add_option("--scenario", meshes.scenario, "scenario (scenes/rail_railhead_20m.yaml)");
  c_meshes->add_option("--set", meshes.sets, "override a scenario key: key=value");
  RoadRoughnessArgs roughness;
  auto* c_roughness = c_exp->add_subcommand(
      "road-roughness", "the thesis's fig. 6.7: reference plane, wheel-path profiles and IRI per ISO class (CSV + SVG)");
  c_roughness->add_option("--out", roughness.out, "output directory")->required();
  c_roughness->add_option("--scenario", roughness.scenario, "road scenario (scenes/road_roughness_30m.yaml)");
  c_roughness->add_option("--classes", roughness.classes, "ISO 8608 classes (A B C)");
  c_roughness->add_option("--set", roughness.sets, "override a scenario key: key=value");

  CalibrateNoiseArgs calibrate;
  auto* c_calibrate = app.add_subcommand(
      "calibrate-noise", "fit the axial-noise keys (sensor.noise_a0_mm..a3_mm) to a unit's measured std table");
  c_calibrate->add_option("measured", calibrate.measured_csv, "CSV: distance_m,std_mm[,angle_deg]")->required();
  c_calibrate->add_option("--out", calibrate.out, "also write the keys to this YAML file");

  CalibrateExtrinsicsArgs extrinsics;
  auto* c_extrinsics = app.add_subcommand(
      "calibrate-extrinsics",
      "refine the cameras' extrinsics from a recording's own motion (calibration.yaml + extrinsics.json)");
  c_extrinsics->add_option("dataset", extrinsics.dataset, "a recording (dataset directory, TUM directory, ROS bag)")
      ->required();
  c_extrinsics->add_option("--out", extrinsics.out, "output directory")->required();
  c_extrinsics->add_option("--calibration", extrinsics.calibration,
                           "calibration.yaml, a ROS camera_info YAML, or an iai_kinect2 calibration folder");
  c_extrinsics->add_option("--gap", extrinsics.gap, "pair rig frame i with i + gap (2)")->check(CLI::Range(1, 64));
  c_extrinsics->add_option("--step", extrinsics.step, "every N-th rig frame opens a pair (1)")->check(CLI::Range(1, 1000));
  c_extrinsics->add_option("--prior-deg", extrinsics.prior_deg, "the nominal rotation's std per axis (0.5)")
      ->check(CLI::Range(0.01, 30.0));
  c_extrinsics->add_option("--prior-mm", extrinsics.prior_mm, "the nominal position's std per axis (5)")
      ->check(CLI::Range(0.1, 500.0));
  c_extrinsics->add_option("--heading-sigma-mm-per-m", extrinsics.heading_sigma_mm_per_m,
                           "the cart's motion off its heading across, mm per metre between the paired frames (1)")
      ->check(CLI::Range(0.0, 1000.0));
  c_extrinsics->add_option("--heading-vertical-sigma-mm-per-m", extrinsics.heading_vertical_sigma_mm_per_m,
                           "... and up (1; a road trailer on its springs: 8)")
      ->check(CLI::Range(0.0, 1000.0));
  c_extrinsics->add_flag("--no-ground-plane", extrinsics.no_ground_plane,
                         "do not take the ground (rail: the ties' tops) as parallel to the cart's x-y plane");

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int code = app.exit(e);
    return code == 0 ? 0 : 2;
  }
  // Results are the same on any thread count; this bounds how many a command uses (a sweep
  // runs several cases at once).
  std::optional<tbb::global_control> thread_limit;
  if (threads > 0) thread_limit.emplace(tbb::global_control::max_allowed_parallelism, std::size_t(threads));
  try {
    if (*c_run) return commandRun(run);
    if (*c_sim) return commandSimulate(sim);
    if (*c_proc) {
      // The pose graph's own options do nothing to a chain: say so rather than ignore them.
      if (proc.mapping != "posegraph")
        for (const char* name : {"--posegraph-span", "--gravity", "--gyro", "--gravity-sigma-floor", "--accel-bias-walk",
                                 "--edge-pitch-bias-urad", "--gyro-noise-density", "--gyro-bias-walk"})
          if (c_proc->count(name) > 0)
            throw InputError(std::string("process: ") + name + " needs --mapping posegraph");
      return commandProcess(proc);
    }
    if (*c_score) return commandScore(score);
    if (*c_conv) return commandConvert(conv);
    if (*c_sweep) {
      sweep.threads = threads;
      return commandSweep(sweep);
    }
    if (*c_record) {
      const std::size_t n = recordFreenect2(record);
      std::printf("%s: %zu frames recorded\n", record.out.c_str(), n);
      return 0;
    }
    if (*c_scene) return commandScene(scene);
    if (*c_precision) return commandDepthPrecision(precision);
    if (*c_calibrate) return commandCalibrateNoise(calibrate);
    if (*c_extrinsics) return commandCalibrateExtrinsics(extrinsics);
    if (*c_speed) return commandDepthSpeed(speed);
    if (*c_railhead) return commandRailheadReliability(railhead);
    if (*c_accumulation) return commandErrorAccumulation(accumulation);
    if (*c_bias) return commandPairBias(bias);
    if (*c_oracle) return commandGraphOracle(oracle);
    if (*c_roughness) return commandRoadRoughness(roughness);
    if (*c_meshes) return commandMeshes(meshes);
  } catch (const InputError& e) {
    std::cerr << "scanbench: error: " << e.what() << "\n";
    return 2;
  } catch (const std::exception& e) {
    std::cerr << "scanbench: failed: " << e.what() << "\n";
    return 1;
  }
  return 0;
}
