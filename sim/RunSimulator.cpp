#include "sim/RunSimulator.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <limits>
#include <numeric>
#include <optional>
#include <nlohmann/json.hpp>

#include "core/AtomicFile.hpp"
#include "core/Pose.hpp"
#include "core/TumDataset.hpp"
#include "scenes/WorldTruth.hpp"
#include "sim/KeyedRandom.hpp"
#include "sim/RayCaster.hpp"

namespace scanbench {

bool SimulationOptions::IsValid(std::string* error) const {
  if (!sensor.IsValid(error)) return false;
  if (!(fps > 0 && fps <= 30)) {
    if (error) *error = "fps must be in (0, 30] (Kinect v2 maximum)";
    return false;
  }
  // The shortest time between two rig frames: one frame interval at one rate; with rates that
  // differ (30/n_c each), the closest two cameras' frames come gcd(n_i, n_j) / 30 s apart.
  double min_gap_s = 1.0 / fps;
  for (std::size_t i = 0; i < camera_fps.size(); ++i) {
    const double f = camera_fps[i];
    if (!(f > 0 && f <= 30)) {
      if (error) *error = "camera " + std::to_string(i) + "'s fps must be in (0, 30] (Kinect v2 maximum)";
      return false;
    }
    min_gap_s = std::min(min_gap_s, 1.0 / f);
  }
  const bool rates_differ = std::any_of(camera_fps.begin(), camera_fps.end(), [&](double f) { return f != camera_fps[0]; });
  if (rates_differ) {
    std::vector<long> n;
    for (std::size_t i = 0; i < camera_fps.size(); ++i) {
      const double divisor = 30.0 / camera_fps[i];
      if (std::abs(divisor - std::round(divisor)) > 1e-6) {
        if (error)
          *error = "cameras at different frame rates must each run at 30/n FPS (the device's 30 Hz, every n-th frame "
                   "kept): camera " + std::to_string(i) + " has " + std::to_string(camera_fps[i]);
        return false;
      }
      n.push_back(std::lround(divisor));
    }
    for (std::size_t i = 0; i < n.size(); ++i)
      for (std::size_t j = i + 1; j < n.size(); ++j)
        if (n[i] != n[j]) min_gap_s = std::min(min_gap_s, double(std::gcd(n[i], n[j])) / 30.0);
  }
  if (!imu.IsValid(error) || !odometry.IsValid(error)) return false;
  if (!(extrinsic_error_deg >= 0 && extrinsic_error_deg <= 10 && extrinsic_error_mm >= 0 && extrinsic_error_mm <= 100)) {
    if (error) *error = "extrinsic_error_deg in [0, 10], extrinsic_error_mm in [0, 100]";
    return false;
  }
  if (!(std::abs(capture_offset_s) <= 1.0 && std::abs(clock_offset_s) <= 1e6 && clock_jitter_s >= 0 &&
        clock_jitter_s <= 0.002)) {
    if (error) *error = "|capture_offset_s| <= 1, clock_jitter_s in [0, 0.002]";
    return false;
  }
  // A frame's instants (each camera's three captures and its color exposure, from its first
  // capture; the stamp lies within the captures) must end before the next frame's begin: the
  // cart only moves forward.
  const double sub = 2 * sensor.subframe_interval_ms * 1e-3;
  const double color_open = sensor.color.enabled ? (sensor.color.delay_ms - sensor.color.exposure_ms / 2) * 1e-3 : 0.0;
  const double color_close = sensor.color.enabled ? (sensor.color.delay_ms + sensor.color.exposure_ms / 2) * 1e-3 : 0.0;
  const double spread = std::abs(capture_offset_s);  // the rig's two cameras
  const double span = spread + std::max(sub, color_close) - std::min(0.0, color_open);
  if (!(span < min_gap_s)) {
    if (error)
      *error = "a frame's captures span " + std::to_string(span * 1e3) + " ms (sub-frames, color exposure, camera " +
               "offset), more than the " + std::to_string(1e3 * min_gap_s) + " ms between frames";
    return false;
  }
  // Readers put the cameras' frames into one rig frame when they lie within kRigToleranceS of
  // each other: the cameras' offset (with its jitter) must say clearly whether they do, and
  // frames of different instants must lie further apart than that.
  const double jitter = 4 * clock_jitter_s;
  if ((spread + jitter >= kRigToleranceS && spread - jitter <= kRigToleranceS) ||
      !(min_gap_s - spread - jitter > kRigToleranceS)) {
    if (error)
      *error = "the cameras capture " + std::to_string(spread * 1e3) + " ms apart (jitter " +
               std::to_string(clock_jitter_s * 1e3) + " ms) with " + std::to_string(min_gap_s * 1e3) +
               " ms between frames: readers group frames within " + std::to_string(kRigToleranceS * 1e3) +
               " ms into one rig frame, so the offset must be clearly below that (one rig frame) or above it, "
               "and the frames more than that apart";
    return false;
  }
  if (settle_s < 0 || end_margin_m < 0 || !(truth_rate_hz > 0)) {
    if (error) *error = "settle_s and end_margin_m must be >= 0, truth_rate_hz > 0";
    return false;
  }
  return true;
}

double SimulationOptions::cameraFramesPerSecond(std::size_t cameras) const {
  double sum = 0;
  for (std::size_t c = 0; c < cameras; ++c) sum += cameraFps(c);
  return sum;
}

double SimulationOptions::rigFramesPerSecond() const {
  if (camera_fps.empty()) return fps;
  // Rates of 30/n_c: over one period of lcm(n_c) device frames, count the frames some camera keeps.
  long period = 1;
  std::vector<long> n;
  for (const double f : camera_fps) {
    n.push_back(std::max(1L, std::lround(30.0 / f)));
    period = std::lcm(period, n.back());
  }
  long kept = 0;
  for (long t = 0; t < period; ++t) kept += std::any_of(n.begin(), n.end(), [t](long d) { return t % d == 0; });
  return double(kept) * 30.0 / double(period);
}

namespace {

/// A standard normal deviate keyed by (seed, key): the same on every run and thread count.
double standardNormal(std::uint64_t seed, std::uint64_t key) {
  const std::uint64_t h1 = splitmix64(seed ^ splitmix64(key)), h2 = splitmix64(h1);
  return std::sqrt(-2.0 * std::log(uniform01(h1))) * std::cos(2.0 * M_PI * uniform01(h2));
}

/// Whether the point is in the camera's image and working range and not occluded.
bool observes(const RayCaster& caster, const KinectV2Options& sensor,
              const Eigen::Isometry3d& T_world_cam, const Eigen::Vector3d& p_world, bool gone) {
  const Eigen::Vector3d p = T_world_cam.inverse() * p_world;
  if (p.z() < sensor.min_range_m || p.z() > sensor.max_range_m) return false;
  const Eigen::Vector2d px = sensor.intrinsics.project(p);
  if (px.x() < 0 || px.y() < 0 || px.x() > sensor.intrinsics.width - 1 ||
      px.y() > sensor.intrinsics.height - 1)
    return false;
  const Eigen::Vector3d ray = p_world - T_world_cam.translation();
  const double distance = ray.norm();
  const float hit = caster.castRay(T_world_cam.translation().cast<float>(),
                                   (ray / distance).cast<float>(), float(distance + 0.01));
  // The first surface hit is the point itself; for a part that is gone, nothing before its place.
  if (gone) return hit <= 0 || hit > distance - 0.003;
  return hit > 0 && hit > distance - 0.003;
}

/// The calibration the dataset carries: the true one, each camera's extrinsic off by the
/// options' calibration error (rotation on the cart side, about the camera's own centre).
RigCalibration writtenCalibration(const RigCalibration& truth, const SimulationOptions& o) {
  RigCalibration written = truth;
  if (o.extrinsic_error_deg == 0 && o.extrinsic_error_mm == 0) return written;
  for (std::size_t c = 0; c < written.cameras.size(); ++c) {
    Eigen::Vector3d w, t;
    for (int k = 0; k < 3; ++k) {
      const std::uint64_t key = splitmix64(o.calibration_seed * 0x2545f4914f6cdd1dULL + c * 8 + k);
      w[k] = normalDeviate(key) * o.extrinsic_error_deg * M_PI / 180;
      t[k] = normalDeviate(splitmix64(key + 3)) * o.extrinsic_error_mm * 1e-3;
    }
    Eigen::Isometry3d& T = written.cameras[c].T_cart_cam;
    if (w.norm() > 0) T.linear() = Eigen::AngleAxisd(w.norm(), w.normalized()).toRotationMatrix() * T.linear();
    T.translation() += t;
  }
  return written;
}

/// What a run needs of its world and vehicle: the window of geometry, the vehicle, the
/// cameras on it, where along the world a position is, and where the recording ends.
struct RunSetup {
  WorldWindow* window;               ///< null: a vehicle-only run that needs no geometry
  const World& world;                ///< the world's truth and track geometry
  Vehicle& vehicle;
  RigCalibration calibration;
  std::function<double(const Eigen::Vector3d&)> station;
  SpeedProfile profile;
  double start_station = 0, end_station = 0;
};

SimulationStats recordRun(RunSetup& setup, const SimulationOptions& o, const std::string& dataset_dir,
                          const SimProgress& progress) {
  using Clock = std::chrono::steady_clock;
  SimulationStats stats;
  const auto t_start = Clock::now();
  const World& world = setup.world;
  Vehicle& cart = setup.vehicle;
  KinectV2Model sensor(o.sensor);
  RigCalibration& calibration = setup.calibration;
  calibration.depth_scale = o.output.depth_scale;
  for (std::size_t c = 0; c < calibration.cameras.size(); ++c) {
    auto& cam = calibration.cameras[c];
    if (o.sensor.color.enabled)
      cam.color = ColorCameraCalibration{o.sensor.color.intrinsics, o.sensor.color.T_depth_color()};
    cam.clock_offset_s = double(c) * o.clock_offset_s;
  }
  // Vehicle-only runs write the vehicle's streams and the truth, no camera frames.
  std::optional<TumDatasetWriter> writer;
  if (!o.vehicle_only) writer.emplace(dataset_dir, writtenCalibration(calibration, o), o.output);
  else std::filesystem::create_directories(dataset_dir);
  double write_s = 0;

  const double end_x = setup.end_station;
  // Recording ends where the vehicle passes end_x, or once a profile ending at rest has
  // stood for a second.
  const double t_end = std::min(setup.profile.timeAtDistance(end_x - setup.start_station), setup.profile.stopTime() + 1.0);
  const std::size_t cameras = calibration.cameras.size();
  if (!o.camera_fps.empty() && o.camera_fps.size() != cameras)
    throw std::invalid_argument(std::to_string(o.camera_fps.size()) + " per-camera frame rates for a rig of " +
                                std::to_string(cameras) + " cameras");
  // Camera c's k-th frame is due at settle_s + k / its rate; a rig frame is the cameras due at
  // the earliest such instant (all of them when the rates are one).
  const auto due = [&](std::size_t c, long k) { return o.settle_s + double(k) / o.cameraFps(c); };
  const auto nextTick = [&](const std::vector<long>& next, std::vector<std::size_t>* members) {
    double t = std::numeric_limits<double>::infinity();
    for (std::size_t c = 0; c < cameras; ++c) t = std::min(t, due(c, next[c]));
    if (members) {
      members->clear();
      for (std::size_t c = 0; c < cameras; ++c)
        if (due(c, next[c]) <= t + 1e-9) members->push_back(c);
    }
    return t;
  };
  int expected = 0;
  {
    std::vector<long> next(cameras, 0);
    std::vector<std::size_t> m;
    for (double t = nextTick(next, &m); t <= t_end && expected < 10000000; t = nextTick(next, &m), ++expected)
      for (std::size_t c : m) ++next[c];
  }
  std::vector<int> observed_frames(world.defects.size(), 0);
  // The cart's streams, each at its own rate, written as the cart reaches their sample times:
  // the true pose, the IMU, the wheel encoders.
  std::filesystem::create_directories(dataset_dir + "/cart");
  TumTrajectoryWriter cart_truth(dataset_dir + "/cart/groundtruth.txt",
                                 "true cart pose in world (simulation), " + std::to_string(o.truth_rate_hz) + " Hz");
  AtomicOfstream imu_file(dataset_dir + "/cart/imu.txt"), odometry_file(dataset_dir + "/cart/odometry.txt");
  imu_file.stream() << "# IMU (simulated MEMS), " << o.imu.rate_hz << " Hz; frame: cart axes (x forward, y left, "
                    << "z up), " << cart.imuHeight() << " m above the cart origin\n"
                    << "# timestamp gx gy gz (rad/s) ax ay az (specific force, m/s^2)\n";
  odometry_file.stream() << "# wheel encoders (left, right), " << o.odometry.counts_per_rev << " counts/rev, "
                         << o.odometry.rate_hz << " Hz; distance_m = mean counts / counts_per_rev x 2 pi x "
                         << "assumed wheel radius " << cart.wheelRadius() * (1 + o.odometry.wheel_radius_error)
                         << " m\n# timestamp left_counts right_counts distance_m\n";
  ImuModel imu(o.imu, o.noise_seed);
  struct Stream {
    double dt;
    long k;
  };
  std::array<Stream, 3> streams = {Stream{1.0 / o.truth_rate_hz, 0}, Stream{1.0 / o.imu.rate_hz, 0},
                                   Stream{1.0 / o.odometry.rate_hz, 0}};
  // The truth at its sample time (interpolated between steps); the IMU and the encoders read
  // the state, stamped with the state's own time (within a step after the sample's).
  const auto record = [&](int stream, double t_sample) {
    char line[256];
    if (stream == 0) {
      cart_truth.add(t_sample, cart.T_world_cart_at(t_sample));
    } else if (stream == 1) {
      Eigen::Vector3d g, a;
      imu.measure(cart.gyro(), cart.specificForce(), &g, &a);
      std::snprintf(line, sizeof line, "%.6f %.9f %.9f %.9f %.9f %.9f %.9f\n", cart.time(), g.x(), g.y(), g.z(),
                    a.x(), a.y(), a.z());
      imu_file.stream() << line;
    } else {
      const std::int64_t left = encoderCounts(cart.encoderWheelAngle(0), o.odometry);
      const std::int64_t right = encoderCounts(cart.encoderWheelAngle(1), o.odometry);
      const double distance = 0.5 * (odometryDistance(left, cart.wheelRadius(), o.odometry) +
                                     odometryDistance(right, cart.wheelRadius(), o.odometry));
      std::snprintf(line, sizeof line, "%.6f %lld %lld %.6f\n", cart.time(), static_cast<long long>(left),
                    static_cast<long long>(right), distance);
      odometry_file.stream() << line;
    }
  };
  // Visits every stream's samples up to t in time order (ties: truth, IMU, encoders).
  const auto sampleUpTo = [&](double t) {
    for (;;) {
      int next = 0;
      for (int i = 1; i < 3; ++i)
        if (streams[i].k * streams[i].dt < streams[next].k * streams[next].dt) next = i;
      const double t_next = streams[next].k * streams[next].dt;
      if (t_next > t + 1e-9) return;
      cart.advanceTo(t_next);
      record(next, t_next);
      ++streams[next].k;
    }
  };
  std::vector<double> last_depth_stamp(calibration.cameras.size(), -1e300), last_color_stamp = last_depth_stamp;
  std::vector<long> next_frame(cameras, 0);  // each camera's frames so far
  std::vector<std::size_t> members;          // the cameras of this rig frame
  for (int k = 0;; ++k) {
    const double t_frame = nextTick(next_frame, &members);
    // The cart where each camera captures each frequency of the frame and where its color
    // exposure opens and closes (camera c triggers c x capture_offset_s after camera 0), and
    // its ground truth at its fixed rate up to then (time only moves forward, so the instants
    // are visited in order).
    // Each camera's own pose: the cart's, the mount, and the mount's deflection then; and
    // the cart's at the first camera's first capture, where the frame is along the world.
    std::vector<std::array<Eigen::Isometry3d, 3>> T_world_cam_at(cameras);
    std::vector<std::array<Eigen::Isometry3d, 2>> T_world_cam_color(cameras);
    std::vector<Eigen::Isometry3d> T_world_cam(cameras, Eigen::Isometry3d::Identity());  // at the stamp: the truth
    Eigen::Isometry3d T_world_cart_first = Eigen::Isometry3d::Identity();
    struct Instant {
      double t;
      std::size_t camera;
      Eigen::Isometry3d* cam;
    };
    std::vector<Instant> instants;
    // The depth frame's stamp (KinectV2Options::depth_stamp: its first capture, or the instant
    // its depth shows, 13.8 ms later at the default interval): its truth is the camera's pose
    // then. The color camera's exposure and stamp follow the first capture (color.delay_ms after it).
    const auto offsets = sensor.captureOffsets();
    const double first_capture = -sensor.stampAfterFirstCapture();
    const auto exposure = sensor.colorExposure();
    for (const std::size_t c : members) {
      const double t_c = t_frame + double(c) * o.capture_offset_s;
      for (int f = 0; f < 3; ++f) instants.push_back({t_c + first_capture + offsets[f], c, &T_world_cam_at[c][f]});
      instants.push_back({t_c, c, &T_world_cam[c]});
      if (o.sensor.color.enabled)
        for (int e = 0; e < 2; ++e) instants.push_back({t_c + first_capture + exposure[e], c, &T_world_cam_color[c][e]});
    }
    std::stable_sort(instants.begin(), instants.end(), [](const Instant& a, const Instant& b) { return a.t < b.t; });
    for (const Instant& i : instants) {
      sampleUpTo(i.t);
      cart.advanceTo(i.t);
      const Eigen::Isometry3d T = cart.T_world_cart_at(i.t);
      if (i.cam == &T_world_cam_at[members.front()][0]) T_world_cart_first = T;
      *i.cam = T * calibration.cameras[i.camera].T_cart_cam * cart.mountDeflection(static_cast<int>(i.camera));
    }
    const double station = setup.station(T_world_cart_first.translation());
    if (station > end_x || t_frame > setup.profile.stopTime() + 1.0) break;
    if (setup.window) setup.window->moveTo(station);
    if (o.vehicle_only) {
      for (const std::size_t c : members) ++next_frame[c];
      ++stats.rig_frames;
      if (progress) progress(stats.rig_frames, expected);
      continue;
    }
    const RayCaster& caster = setup.window->caster();
    RigFrame rig;
    rig.index = k;
    for (const std::size_t c : members) {
      const auto& cam = calibration.cameras[c];
      const std::uint64_t key = (std::uint64_t(next_frame[c]) << 8) | c;
      // The camera's time stamp: its capture time on its own clock, with the host's jitter.
      const double t_capture = t_frame + double(c) * o.capture_offset_s;
      const double stamp = t_capture + cam.clock_offset_s + o.clock_jitter_s * standardNormal(o.noise_seed ^ 0x6a6974ULL, key);
      std::vector<Eigen::Vector3d> others;  // the other units' emitters, for interference
      if (o.sensor.interference)
        for (const std::size_t c2 : members)
          if (c2 != c) others.push_back(T_world_cam_at[c2][0].translation());
      // The sensor's physics runs on true time (warm-up drift); the frame carries its stamp.
      rig.frames.push_back(
          sensor.render(caster, world, T_world_cam_at[c], t_capture, static_cast<int>(c), o.noise_seed, key, others));
      rig.frames.back().t = std::max(stamp, last_depth_stamp[c] + 1e-6);  // jitter never reorders frames
      last_depth_stamp[c] = rig.frames.back().t;
      if (o.sensor.color.enabled) {
        Frame& f = rig.frames.back();
        f.color = sensor.renderColor(caster, world, T_world_cam_color[c][0], T_world_cam_color[c][1], o.noise_seed, key);
        f.t_color = std::max(t_capture + first_capture + cam.clock_offset_s +
                                 o.sensor.color.delay_ms * 1e-3 +
                                 o.clock_jitter_s * standardNormal(o.noise_seed ^ 0x636f6cULL, key),
                             last_color_stamp[c] + 1e-6);
        last_color_stamp[c] = f.t_color;
      }
    }
    for (std::size_t i = 0; i < world.defects.size(); ++i) {
      bool seen = false;
      const TrueDefect& d = world.defects[i];
      const bool gone = d.type == "missing_spike" || d.type == "missing_bolt";
      // A bolt's truth is its axis inside the web: its place is seen where its head's or its
      // nut's is (across the track, about world y).
      std::vector<Eigen::Vector3d> places = {d.position};
      if (d.type == "missing_bolt") {
        const Eigen::Vector3d end(0.0, d.size_m / 2 - 0.01, 0.0);
        places = {d.position + end, d.position - end};
      }
      for (const std::size_t c : members)
        for (const auto& p : places) seen |= observes(caster, o.sensor, T_world_cam[c], p, gone);
      observed_frames[i] += seen;
    }
    const auto t_write = Clock::now();
    writer->write(rig, &T_world_cam);
    write_s += std::chrono::duration<double>(Clock::now() - t_write).count();
    ++stats.rig_frames;
    stats.camera_frames += static_cast<int>(rig.frames.size());
    for (const std::size_t c : members) ++next_frame[c];
    if (progress) progress(stats.rig_frames, expected);
  }
  if (stats.rig_frames == 0)
    throw std::invalid_argument("the vehicle never reaches its recording window: " + world.type +
                                " too short for start_x_m, settle time and end margin");
  const auto t_write = Clock::now();
  if (writer) writer->finish();
  cart_truth.commit();
  imu_file.commit();
  odometry_file.commit();
  writeWorldTruth(world, dataset_dir + "/truth", o.vehicle_only ? nullptr : &observed_frames);
  {
    // The IMU's biases at the end of the run (turn-on plus random walk), to score what the
    // core learns of them.
    AtomicOfstream out(dataset_dir + "/truth/imu.json");
    const Eigen::Vector3d& g = imu.gyroBias();
    const Eigen::Vector3d& a = imu.accelBias();
    out.stream() << nlohmann::json{{"t", cart.time()},
                                   {"gyro_bias_rad_s", {g.x(), g.y(), g.z()}},
                                   {"accel_bias_m_s2", {a.x(), a.y(), a.z()}}}
                        .dump(2)
                 << "\n";
    out.commit();
  }
  write_s += std::chrono::duration<double>(Clock::now() - t_write).count();
  stats.write_s = write_s;
  stats.simulate_s = std::chrono::duration<double>(Clock::now() - t_start).count() - write_s;
  stats.bytes_written = writer ? writer->bytesWritten() : 0;
  stats.motion_s = cart.time();
  stats.world_triangles = setup.window ? setup.window->trianglesBuilt() : 0;
  return stats;
}


}  // namespace

SimulationStats simulateRailRun(const RailWorldOptions& world_options, const SimulationOptions& o,
                                const std::string& dataset_dir, const SimProgress& progress,
                                const WorldWindowOptions& window_options) {
  std::string error;
  if (!o.IsValid(&error) || !o.cart.IsValid(&error) || !o.rig.IsValid(&error)) throw std::invalid_argument(error);
  // The cart runs on the track's geometry alone: a vehicle-only run builds no world but the
  // first metre (which carries the truth of every defect).
  std::optional<WorldWindow> window;
  World info;
  if (o.vehicle_only) {
    info = buildRailWorldTile(world_options, 0.0, 1.0);
    info.mesh = TriangleMesh{};
  } else {
    window.emplace(WorldWindow::rail(world_options, window_options));
  }
  const World& world = window ? window->world() : info;
  const RailGeometry& rail = world.rail;
  std::vector<CameraCalibration> cameras = railRigCameras(rail, o.rig, o.sensor.intrinsics);
  std::vector<Eigen::Isometry3d> mounts;
  for (const auto& c : cameras) mounts.push_back(c.T_cart_cam);
  RailCart cart(rail, o.cart, mounts);
  RunSetup setup{window ? &*window : nullptr, world, cart, {},
                 [&rail](const Eigen::Vector3d& p) { return rail.alignment.station(p); },
                 o.cart.profile(), o.cart.start_x_m, rail.length_m - o.end_margin_m};
  setup.calibration.cameras = cameras;
  return recordRun(setup, o, dataset_dir, progress);
}

SimulationStats simulateRoadRun(const RoadWorldOptions& world_options, const SimulationOptions& o,
                                const std::string& dataset_dir, const SimProgress& progress,
                                const WorldWindowOptions& window_options) {
  std::string error;
  if (!o.IsValid(&error) || !o.trailer.IsValid(&error) || !o.road_rig.IsValid(&error))
    throw std::invalid_argument(error);
  const SpeedProfile profile = o.trailer.profile();
  // The geometry in reach must hold the trailer's height field after the vehicle's travel
  // between two frames (the window moves once a frame), with a metre to spare.
  const double slack = window_options.reach_m - o.trailer.heightFieldAhead_m() - 1.0;
  if (!(profile.maxSpeed() / o.fps <= slack))
    throw std::invalid_argument("road run: " + std::to_string(profile.maxSpeed() / o.fps) +
                                " m between frames is more than the world window holds ahead (" +
                                std::to_string(slack) + " m): raise the frame rate");
  WorldWindow window = WorldWindow::road(world_options, window_options);
  window.moveTo(o.trailer.start_x_m);
  const double length = world_options.length_m, half_width = world_options.width_m / 2 - 1e-3;
  // The trailer's tyres and the tow vehicle's ride the world's own surface, ray-cast straight
  // down; past the road's ends and edges it carries on as at them.
  const RoadHeight height = [&window, length, half_width](double x, double y) {
    const Eigen::Vector3f from(float(std::clamp(x, 1e-3, length - 1e-3)), float(std::clamp(y, -half_width, half_width)), 5.0f);
    const float t = window.caster().castRay(from, Eigen::Vector3f(0, 0, -1), 10.0f);
    if (!(t > 0))
      throw std::runtime_error("road run: no road surface under (" + std::to_string(x) + ", " + std::to_string(y) + ")");
    return 5.0 - double(t);
  };
  std::vector<CameraCalibration> cameras = roadRigCameras(o.road_rig, o.sensor.intrinsics);
  std::vector<Eigen::Isometry3d> mounts;
  for (const auto& c : cameras) mounts.push_back(c.T_cart_cam);
  RoadTrailer trailer(o.trailer, height, mounts);
  RunSetup setup{&window, window.world(), trailer, {}, [](const Eigen::Vector3d& p) { return p.x(); },
                 profile, o.trailer.start_x_m, length - o.end_margin_m};
  setup.calibration.cameras = cameras;
  return recordRun(setup, o, dataset_dir, progress);
}

}  // namespace scanbench
