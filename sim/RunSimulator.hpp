#pragma once
/// Simulates one run of the rail rig or the road rig over a world and records it as a dataset
/// (DESIGN.md "Files"): the vehicle moves in MuJoCo, each camera renders at its frame times.
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "core/TumDataset.hpp"
#include "scenes/World.hpp"
#include "sim/CartSensors.hpp"
#include "sim/KinectV2Model.hpp"
#include "sim/RailCart.hpp"
#include "sim/RailRig.hpp"
#include "sim/RoadRig.hpp"
#include "sim/RoadTrailer.hpp"
#include "sim/WorldWindow.hpp"

namespace scanbench {

/// Both rigs carry two cameras (cam0, cam1).
inline constexpr std::size_t kRigCameraCount = 2;

struct SimulationOptions {
  KinectV2Options sensor;
  RailCartOptions cart;            ///< rail runs
  RailRigOptions rig;
  RoadTrailerOptions trailer;      ///< road runs
  RoadRigOptions road_rig;
  double fps = 2.0;                ///< every camera's frame rate (the fastest's, with camera_fps)
  /// One frame rate per camera, when they differ (empty: every camera at `fps`). A Kinect v2
  /// runs at 30 Hz and a lower rate keeps every n-th frame, so differing rates must be 30/n
  /// (30, 15, 10, 7.5, 6, 5, 3, 2.5, 2, ...): the cameras then capture on one 1/30 s grid, a
  /// rig frame holds the cameras that capture at its instant, and camera c's k-th frame is at
  /// settle_s + k / camera_fps[c] (plus its capture offset).
  std::vector<double> camera_fps;
  double cameraFps(std::size_t camera) const { return camera_fps.empty() ? fps : camera_fps.at(camera); }
  /// Camera frames per second of a rig of `cameras`, all cameras together.
  double cameraFramesPerSecond(std::size_t cameras) const;
  /// Rig frames per second: `fps`, or with rates that differ, the instants any camera captures at.
  double rigFramesPerSecond() const;
  /// Cameras are not triggered together: camera c captures c x capture_offset_s after camera
  /// 0, its clock reads c x clock_offset_s ahead of the cart's (the rig's computers are
  /// synchronised in software), and each time stamp carries the host's jitter (std).
  double capture_offset_s = 0.0;
  double clock_offset_s = 0.0;
  double clock_jitter_s = 0.0;
  /// The calibration written with the frames is the rig's true one off by this much: each
  /// camera's rotation about each cart axis and its position along each, Gaussian with these
  /// std, drawn from `calibration_seed` (a rig measured by hand; both runs of a scenario share
  /// it). The frames and the ground truth keep the true mounts.
  double extrinsic_error_deg = 0.0;
  double extrinsic_error_mm = 0.0;
  std::uint64_t calibration_seed = 1;
  double settle_s = 2.0;           ///< recording starts once the cart is at speed
  double end_margin_m = 0.6;       ///< stop when the cart is this close to the track's end
  std::uint64_t noise_seed = 1;
  double truth_rate_hz = 100.0;    ///< cart/groundtruth.txt rate
  DatasetWriteOptions output;      ///< color format, EXR
  ImuOptions imu;                  ///< cart/imu.txt
  OdometryOptions odometry;        ///< cart/odometry.txt
  /// Only the vehicle: cart/ streams and truth/, no camera frames (vehicle dynamics studies).
  bool vehicle_only = false;
  /// The options every run shares (the vehicle's and the mount's are checked by each run).
  bool IsValid(std::string* error) const;
};

struct SimulationStats {
  int rig_frames = 0;
  int camera_frames = 0;
  double simulate_s = 0.0;         ///< wall time of physics and rendering
  double write_s = 0.0;            ///< wall time of encoding and writing
  std::size_t bytes_written = 0;
  std::size_t world_triangles = 0; ///< built over the run, all tiles
  double motion_s = 0.0;           ///< simulated time the vehicle moved through
};

using SimProgress = std::function<void(int frame, int expected_frames)>;

/// Records a run of the rail cart over the world of `world_options` into `dataset_dir`
/// (created), building the world tile by tile around the cart (WorldWindow). Throws
/// std::invalid_argument on bad options, std::runtime_error on I/O or simulation failure.
SimulationStats simulateRailRun(const RailWorldOptions& world_options, const SimulationOptions& options,
                                const std::string& dataset_dir, const SimProgress& progress = {},
                                const WorldWindowOptions& window = {});

/// The geometry kept around the road rig: the trailer's height field reaches 9 m ahead of
/// the axle (by default), and the vehicle moves up to 5 m between frames.
inline WorldWindowOptions roadWindowOptions() { return {20.0, 15.0}; }

/// Records a run of the road trailer (options.trailer, options.road_rig) over a road world.
SimulationStats simulateRoadRun(const RoadWorldOptions& world_options, const SimulationOptions& options,
                                const std::string& dataset_dir, const SimProgress& progress = {},
                                const WorldWindowOptions& window = roadWindowOptions());

}  // namespace scanbench
