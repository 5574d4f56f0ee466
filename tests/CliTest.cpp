// The command-line contract: exit codes, one-line errors, no half-written output, and a small
// end-to-end run with its report.
#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <set>
#include <sstream>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <sys/wait.h>

#include "TestWorlds.hpp"
#include "core/Metrics.hpp"
#include "core/Pipeline.hpp"
#include "core/PointMap.hpp"
#include "core/FrameSource.hpp"
#include "core/PriorMap.hpp"
#include "capture/Freenect2Recorder.hpp"
#include "core/Calibration.hpp"
#include "core/TumDataset.hpp"
#include "scenes/MeshShapes.hpp"

namespace scanbench {
namespace {

struct Outcome {
  int code;
  std::string output;  ///< stdout and stderr
};

Outcome runCli(const std::string& args) {
  const std::string cmd = std::string(SCANBENCH_EXE) + " " + args + " 2>&1";
  FILE* pipe = popen(cmd.c_str(), "r");
  std::string out;
  std::array<char, 4096> buf;
  while (std::size_t n = fread(buf.data(), 1, buf.size(), pipe)) out.append(buf.data(), n);
  const int status = pclose(pipe);
  return {WIFEXITED(status) ? WEXITSTATUS(status) : -1, out};
}

/// Runs a shell command (not scanbench), its stdout and stderr together.
Outcome runShell(const std::string& cmd) {
  FILE* pipe = popen((cmd + " 2>&1").c_str(), "r");
  std::string out;
  std::array<char, 4096> buf;
  while (std::size_t n = fread(buf.data(), 1, buf.size(), pipe)) out.append(buf.data(), n);
  const int status = pclose(pipe);
  return {WIFEXITED(status) ? WEXITSTATUS(status) : -1, out};
}

std::string writeScenario(const std::string& dir, const std::string& name, const std::string& text) {
  const std::string path = dir + "/" + name;
  std::ofstream(path) << text;
  return path;
}

/// The lines that are not progress reports ("simulate survey 3/40", "process inspection 7/9").
std::vector<std::string> messageLines(const std::string& s) {
  std::vector<std::string> lines;
  std::stringstream ss(s);
  std::string line;
  while (std::getline(ss, line))
    if (line.rfind("simulate ", 0) != 0 && line.rfind("process ", 0) != 0) lines.push_back(line);
  return lines;
}

void expectCleanFailure(const Outcome& o, const std::string& out, const std::vector<std::string>& mentions) {
  EXPECT_EQ(o.code, 2) << o.output;
  const auto lines = messageLines(o.output);
  ASSERT_EQ(lines.size(), 1u) << o.output;
  EXPECT_EQ(lines[0].rfind("scanbench: error: ", 0), 0u) << o.output;
  for (const auto& m : mentions) EXPECT_NE(lines[0].find(m), std::string::npos) << o.output;
  EXPECT_FALSE(std::filesystem::exists(out));
  EXPECT_FALSE(std::filesystem::exists(out + ".partial"));
}

TEST(Cli, MalformedScenarioExits2NamingFileAndPlace) {
  const std::string dir = testing::tempDir("cli_bad");
  const std::string path = writeScenario(dir, "broken.yaml", "seed: 1\nworld: {length_m: [1, 2\n");
  expectCleanFailure(runCli("run " + path + " --out " + dir + "/out"), dir + "/out", {path, "malformed YAML"});
}

TEST(Cli, UnknownKeyExits2NamingFileAndKey) {
  const std::string dir = testing::tempDir("cli_unknown");
  const std::string path = writeScenario(dir, "typo.yaml", "seed: 1\nvehicle:\n  sped_mps: 0.1\n");
  expectCleanFailure(runCli("run " + path + " --out " + dir + "/out"), dir + "/out",
                     {path, "vehicle.sped_mps", "speed_mps"});
  // The same through --set.
  const std::string ok = writeScenario(dir, "ok.yaml", "seed: 1\n");
  expectCleanFailure(runCli("simulate " + ok + " --out " + dir + "/out --set cameras.fsp=5"),
                     dir + "/out", {"cameras.fsp"});
}

TEST(Cli, OutOfRangeValueExits2NamingKeyAndRange) {
  const std::string dir = testing::tempDir("cli_range");
  const std::string ok = writeScenario(dir, "ok.yaml", "seed: 1\n");
  expectCleanFailure(runCli("run " + ok + " --out " + dir + "/out --set cameras.fps=60"),
                     dir + "/out", {"cameras.fps", "60", "30"});
  expectCleanFailure(runCli("run " + ok + " --out " + dir + "/out --set vehicle.speed_mps=fast"),
                     dir + "/out", {"vehicle.speed_mps", "a number"});
}

TEST(Cli, MissingInputsExit2) {
  const std::string dir = testing::tempDir("cli_missing");
  expectCleanFailure(runCli("run " + dir + "/nope.yaml --out " + dir + "/out"), dir + "/out", {"nope.yaml"});
  expectCleanFailure(runCli("process " + dir + "/nodata --out " + dir + "/out"), dir + "/out", {"nodata"});
}

/// A two-frame dataset: a rail frame, then `second` (a frame of another world or an empty one).
std::string twoFrameDataset(const std::string& dir, bool second_empty) {
  const World rail = buildRailWorld(testing::tinyTrack(2.0));
  const RigCalibration rig = testing::railRig(rail);
  const KinectV2Model sensor{KinectV2Options{}};
  const RayCaster rail_caster(rail.mesh);
  // A wall 2 m ahead of the cameras: in range everywhere, nothing like the track.
  World wall;
  wall.materials = {Material{}};
  Eigen::Isometry3d T_wall = testing::cartAt(rail, 1.0) * rig.cameras[0].T_cart_cam;
  T_wall.translate(Eigen::Vector3d(0, 0, 2.0));
  addBox(wall.mesh, T_wall, {3.0, 3.0, 0.01}, 0);
  const RayCaster wall_caster(wall.mesh);
  TumDatasetWriter writer(dir, rig);
  writer.write(testing::renderRig(rail, rail_caster, sensor, rig, testing::cartAt(rail, 1.0), 0));
  RigFrame second = testing::renderRig(wall, wall_caster, sensor, rig, testing::cartAt(rail, 1.0), 1);
  if (second_empty) second.frames[1].depth_m.setTo(0);
  writer.write(second);
  writer.finish();
  return dir;
}

TEST(Cli, FramesWithoutOverlapExit2NamingTheFrames) {
  const std::string dir = testing::tempDir("cli_overlap");
  const std::string ds = twoFrameDataset(dir + "/ds", false);
  expectCleanFailure(runCli("process " + ds + " --out " + dir + "/out"), dir + "/out",
                     {ds, "frame 1", "no overlap with frame 0", "at the start", "where the registration ended"});
}

TEST(Cli, EmptyFrameExits2NamingTheFrame) {
  const std::string dir = testing::tempDir("cli_empty");
  const std::string ds = twoFrameDataset(dir + "/ds", true);
  expectCleanFailure(runCli("process " + ds + " --out " + dir + "/out"), dir + "/out",
                     {ds, "frame 1", "cam1", "empty depth image"});
}

TEST(Cli, SceneExportsRoadWorldWithTruth) {
  const std::string dir = testing::tempDir("cli_road");
  const std::string path = writeScenario(dir, "road.yaml", R"(seed: 3
world: {type: road, length_m: 12, iso_class: C}
defects:
  potholes:
    - {x_m: 6, y_m: -0.9, diameter_m: 0.3, depth_mm: 40}
)");
  const Outcome o = runCli("scene " + path + " --export " + dir + "/road.ply --truth " + dir + "/truth");
  ASSERT_EQ(o.code, 0) << o.output;
  for (const char* f : {"road.ply", "road.png", "truth/defects.json", "truth/world.json", "truth/road_profile.csv"})
    EXPECT_TRUE(std::filesystem::exists(dir + "/" + f)) << f;
  std::ifstream csv(dir + "/truth/road_profile.csv");
  std::string header;
  std::getline(csv, header);
  EXPECT_EQ(header, "x_m,z_left_m,z_right_m");
  const auto world = nlohmann::json::parse(std::ifstream(dir + "/truth/world.json"));
  EXPECT_GT(world["iri_m_per_km"]["left"].get<double>(), 0.0);
  const auto defects = nlohmann::json::parse(std::ifstream(dir + "/truth/defects.json"));
  ASSERT_EQ(defects["defects"].size(), 1u);
  EXPECT_EQ(defects["defects"][0]["type"], "pothole");
}

TEST(Cli, RoadFramesRegisterOnTheRoadsTexture) {
  // Straight down over a road the geometry fixes only height, roll and pitch: without the
  // color term every pair is ill-conditioned, with it none is and the path is sub-millimetre.
  const std::string dir = testing::tempDir("cli_road_color");
  const std::string path = writeScenario(dir, "road.yaml", R"(seed: 8
world: {type: road, length_m: 3.2, iso_class: B}
vehicle: {speed_mps: 0.4}
cameras: {fps: 5}
)");
  const Outcome o = runCli("simulate " + path + " --out " + dir + "/data --run survey");
  ASSERT_EQ(o.code, 0) << o.output;
  const auto trajectory = [&](const std::string& out, const std::string& extra) {
    const Outcome p = runCli("process " + dir + "/data --out " + dir + "/" + out + extra);
    EXPECT_EQ(p.code, 0) << p.output;
    std::ifstream in(dir + "/" + out + "/report.json");
    return nlohmann::json::parse(in)["trajectory"];
  };
  const nlohmann::json color = trajectory("color", ""), geometry = trajectory("geometry", " --photometric-weight-mm 0");
  const int poses = color["poses"].get<int>();
  ASSERT_GE(poses, 12);
  EXPECT_EQ(color["failed_frames"].get<int>(), 0);
  EXPECT_LT(color["ate_rmse_m"].get<double>(), 0.5e-3);
  EXPECT_EQ(geometry["failed_frames"].get<int>(), poses - 1);
  EXPECT_GT(geometry["ate_rmse_m"].get<double>(), 2 * color["ate_rmse_m"].get<double>());
  // A finest gate far inside the depth noise leaves too few correspondences: every pair fails.
  const nlohmann::json tight = trajectory("tight", " --finest-gate-mm 0.1");
  EXPECT_EQ(tight["failed_frames"].get<int>(), poses - 1);
  // Without the wheels the first pair's along-track start is searched: the texture's basin is
  // millimetres, so the search refines its step where the color term decides.
  const nlohmann::json no_wheels = trajectory("no_wheels", " --no-odometry");
  EXPECT_EQ(no_wheels["failed_frames"].get<int>(), 0);
  EXPECT_LT(no_wheels["ate_rmse_m"].get<double>(), 0.5e-3);
}

TEST(Cli, SimulatesTheRoadTrailerThroughASpeedProfile) {
  const std::string dir = testing::tempDir("cli_road_sim");
  // Accelerate, cruise, brake to a stop: recording ends a second after the stop.
  const std::string path = writeScenario(dir, "road.yaml", R"(seed: 4
world: {type: road, length_m: 8, iso_class: C}
vehicle: {speed_profile: [[0, 0], [1, 0.4], [5, 0.4], [6, 0]]}
cameras: {fps: 5}
sensor: {color: false}
)");
  const Outcome o = runCli("simulate " + path + " --out " + dir + "/data --run survey");
  ASSERT_EQ(o.code, 0) << o.output;
  TumDatasetReader reader(dir + "/data");
  // Frames from the settle time (2 s) to a second after the stop (7 s), at 5 FPS.
  EXPECT_EQ(reader.size(), 26u);
  ASSERT_EQ(reader.calibration().cameras.size(), 2u);
  for (const auto& cam : reader.calibration().cameras) {
    EXPECT_NEAR(cam.T_cart_cam.linear().col(2).z(), -1.0, 1e-9);  // looking straight down
    EXPECT_NEAR(cam.T_cart_cam.translation().z(), 0.75, 1e-9);
    EXPECT_NEAR(std::abs(cam.T_cart_cam.translation().y()), 0.9, 1e-9);  // over the wheel paths
  }
  // The road fills the view about 0.75 m below the camera.
  const RigFrame f = reader.read(10);
  std::vector<float> depths;
  for (int v = 0; v < f.frames[0].depth_m.rows; v += 8)
    for (int u = 0; u < f.frames[0].depth_m.cols; u += 8)
      if (float d = f.frames[0].depth_m.at<float>(v, u); d > 0) depths.push_back(d);
  ASSERT_GT(depths.size(), 3000u);
  std::nth_element(depths.begin(), depths.begin() + depths.size() / 2, depths.end());
  EXPECT_NEAR(depths[depths.size() / 2], 0.75, 0.02);
  // The profile covers 2 m, 1.4 m of them after the first frame (t = 2 s): the camera's path,
  // and the encoders over the whole (0.5 % radius error).
  const Trajectory truth = reader.groundTruth(0);
  ASSERT_EQ(truth.size(), 26u);
  const double moved = (truth.back().T.translation() - truth.front().T.translation()).norm();
  EXPECT_NEAR(moved, 1.4, 0.02);
  EXPECT_LT((truth.back().T.translation() - truth[truth.size() - 3].T.translation()).norm(), 1e-3);  // stood still
  const WheelOdometry odo = WheelOdometry::read(dir + "/data/cart/odometry.txt");
  EXPECT_NEAR(odo.distance_m.back(), 2.0 * 1.005, 0.02);
  EXPECT_TRUE(std::filesystem::exists(dir + "/data/truth/road_profile.csv"));
  EXPECT_TRUE(std::filesystem::exists(dir + "/data/cart/imu.txt"));
  // The wheel-path profiles from the run's map, scored against the true profiles.
  const Outcome p = runCli("process " + dir + "/data --out " + dir + "/proc --road-profile");
  ASSERT_EQ(p.code, 0) << p.output;
  const Outcome sc = runCli("score " + dir + "/proc --truth " + dir + "/data");
  ASSERT_EQ(sc.code, 0) << sc.output;
  EXPECT_NE(sc.output.find("roughness.iri_left_m_per_km"), std::string::npos) << sc.output;
  {
    std::ifstream csv(dir + "/proc/road_profile.csv");
    std::string header;
    std::getline(csv, header);
    EXPECT_EQ(header, "x_m,z_left_m,z_right_m");
    std::ifstream in(dir + "/proc/report.json");
    const nlohmann::json r = nlohmann::json::parse(in)["roughness"];
    for (const char* side : {"left", "right"}) {
      const std::string s = side;
      EXPECT_GT(r["truth_iri_" + s + "_m_per_km"].get<double>(), 1.0);
      EXPECT_LT(std::abs(r["iri_" + s + "_error_percent"].get<double>()), 5.0) << s;  // the issue's target
      EXPECT_LT(r["profile_" + s + "_rms_error_mm"].get<double>(), 1.0) << s;
      EXPECT_GT(r["coverage_" + s].get<double>(), 0.99) << s;
    }
    // The stretch measured: the 1.4 m travelled and the 1.06 m the 70.6 deg field spans along
    // the road from 0.75 m.
    EXPECT_NEAR(r["x_last_m"].get<double>() - r["x_first_m"].get<double>(), 1.4 + 1.06, 0.08);
  }
  // The vehicle alone: its streams and the truth, the same motion, no camera frames.
  const Outcome v = runCli("simulate " + path + " --out " + dir + "/vehicle --run survey --vehicle-only");
  ASSERT_EQ(v.code, 0) << v.output;
  EXPECT_NE(v.output.find("s of road vehicle motion"), std::string::npos) << v.output;
  EXPECT_FALSE(std::filesystem::exists(dir + "/vehicle/cam0"));
  EXPECT_TRUE(std::filesystem::exists(dir + "/vehicle/truth/road_profile.csv"));
  const auto lastLine = [](const std::string& file) {
    std::ifstream in(file);
    std::string line, last;
    while (std::getline(in, line)) last = line;
    return last;
  };
  EXPECT_EQ(lastLine(dir + "/vehicle/cart/groundtruth.txt"), lastLine(dir + "/data/cart/groundtruth.txt"));
  // A profile that does not start at t = 0 is bad input naming the key.
  const std::string bad = writeScenario(dir, "bad.yaml", R"(world: {type: road, length_m: 8}
vehicle: {speed_profile: [[1, 0.2], [3, 0.4]]}
)");
  expectCleanFailure(runCli("simulate " + bad + " --out " + dir + "/bad"), dir + "/bad",
                     {bad, "vehicle.speed_profile", "t = 0"});
}

TEST(Cli, DepthStampedWhereItsDepthShows) {
  // `sensor.depth_stamp: depth`: the frames keep their stamps and truths, and their captures
  // (and the color exposure, which follows them) come 13.8 ms earlier, so that each depth shows
  // the pose at its stamp (KinectV2Model.MovingDepthShowsTheCapturesWeightedMeanInstant).
  const std::string dir = testing::tempDir("cli_depth_stamp");
  const std::string path = writeScenario(dir, "s.yaml", R"(seed: 3
world: {length_m: 2.0, first_joint_x_m: 100, ballast_stones_per_m2: 250}
vehicle: {speed_mps: 0.1}
sensor: {color_scale: 0.25}
)");
  ASSERT_EQ(runCli("simulate " + path + " --out " + dir + "/first").code, 0);
  ASSERT_EQ(runCli("simulate " + path + " --out " + dir + "/depth --set sensor.depth_stamp=depth").code, 0);
  const auto lines = [&](const std::string& file) {
    std::vector<std::string> out;
    std::ifstream in(dir + "/" + file);
    for (std::string line; std::getline(in, line);)
      if (!line.empty() && line[0] != '#') out.push_back(line);
    return out;
  };
  EXPECT_EQ(lines("first/cam0/depth.txt"), lines("depth/cam0/depth.txt"));
  EXPECT_EQ(lines("first/cam0/groundtruth.txt"), lines("depth/cam0/groundtruth.txt"));
  const auto c_first = lines("first/cam0/rgb.txt"), c_depth = lines("depth/cam0/rgb.txt");
  ASSERT_EQ(c_first.size(), c_depth.size());
  ASSERT_GT(c_first.size(), 4u);
  for (std::size_t i = 0; i < c_first.size(); ++i)
    EXPECT_NEAR(std::stod(c_depth[i]) - std::stod(c_first[i]), -0.0138, 1e-4) << i;
  // At speed the depth images differ: they were taken elsewhere.
  const std::string last = lines("first/cam0/depth.txt").back();
  const std::string png = last.substr(last.find(' ') + 1);
  const auto bytes = [](const std::string& file) {
    std::ostringstream ss;
    ss << std::ifstream(file, std::ios::binary).rdbuf();
    return ss.str();
  };
  EXPECT_NE(bytes(dir + "/first/cam0/" + png), bytes(dir + "/depth/cam0/" + png)) << png;
}

TEST(Cli, SimulatedDatasetCarriesClocksColorAndExr) {
  const std::string dir = testing::tempDir("cli_clocks");
  const std::string path = writeScenario(dir, "clocks.yaml", R"(seed: 3
world: {length_m: 2.0, first_joint_x_m: 100, ballast_stones_per_m2: 250}
cameras: {fps: 5, clock_offset_ms: 5, capture_offset_ms: 3, clock_jitter_ms: 0.5}
sensor: {color_scale: 0.25, color_delay_ms: 8}
output: {exr: true}
)");
  const std::string out = dir + "/ds";
  const Outcome o = runCli("simulate " + path + " --out " + out);
  ASSERT_EQ(o.code, 0) << o.output;
  const TumDatasetReader reader(out);
  const auto& cal = reader.calibration();
  ASSERT_EQ(cal.cameras.size(), 2u);
  ASSERT_TRUE(cal.cameras[1].color.has_value());
  EXPECT_EQ(cal.cameras[1].color->intrinsics.width, 480);
  EXPECT_NEAR(cal.cameras[1].clock_offset_s - cal.cameras[0].clock_offset_s, 0.005, 1e-12);
  ASSERT_GT(reader.size(), 3u);
  const auto stamps = [&](const std::string& file) {
    std::vector<double> t;
    std::ifstream in(out + "/" + file);
    std::string line;
    while (std::getline(in, line))
      if (!line.empty() && line[0] != '#') t.push_back(std::stod(line));
    return t;
  };
  const auto d0 = stamps("cam0/depth.txt"), d1 = stamps("cam1/depth.txt"), c1 = stamps("cam1/rgb.txt");
  ASSERT_EQ(d0.size(), d1.size());
  ASSERT_EQ(c1.size(), d1.size());
  double offset = 0, jitter = 0;
  for (std::size_t i = 0; i < d0.size(); ++i) {
    offset += (d1[i] - d0[i]) / d0.size();
    jitter += std::pow(d1[i] - d0[i] - 0.008, 2) / d0.size();
    EXPECT_NEAR(c1[i] - d1[i], 0.008, 0.003);  // color after depth, each with its own jitter
  }
  EXPECT_NEAR(offset, 0.008, 0.001);  // 3 ms later capture + 5 ms clock offset
  EXPECT_GT(std::sqrt(jitter), 0.0002);  // two stamps' jitter: 0.7 ms expected
  EXPECT_LT(std::sqrt(jitter), 0.0015);
  // Color registered to depth by the reader; EXR frames with ground truth beside the PNGs.
  const RigFrame f = reader.read(1);
  EXPECT_EQ(f.frames[1].bgr.size(), f.frames[1].depth_m.size());
  EXPECT_GT(cv::countNonZero(f.frames[1].bgr.reshape(1)), f.frames[1].bgr.total());
  int exr = 0;
  for (const auto& e : std::filesystem::directory_iterator(out + "/cam0/exr")) exr += e.path().extension() == ".exr";
  EXPECT_EQ(exr, int(d0.size()));

  // The cart's IMU (200 Hz) and wheel encoders (100 Hz) over the same span as its ground truth.
  const auto rows = [&](const std::string& file) {
    std::vector<std::vector<double>> r;
    std::ifstream in(out + "/" + file);
    std::string line;
    while (std::getline(in, line)) {
      if (line.empty() || line[0] == '#') continue;
      std::istringstream ss(line);
      std::vector<double> v;
      for (double x; ss >> x;) v.push_back(x);
      r.push_back(v);
    }
    return r;
  };
  const auto imu = rows("cart/imu.txt"), odo = rows("cart/odometry.txt"), truth = rows("cart/groundtruth.txt");
  ASSERT_GT(imu.size(), 400u);
  ASSERT_EQ(imu[0].size(), 7u);
  ASSERT_EQ(odo[0].size(), 4u);
  const double span = truth.back()[0] - truth.front()[0];
  EXPECT_NEAR(imu.size(), 200 * span, 3);
  EXPECT_NEAR(odo.size(), 100 * span, 3);
  double az = 0, gx = 0, gx2 = 0;
  std::size_t n = 0;
  for (const auto& r : imu)
    if (r[0] > 2.0) az += r[6], gx += r[1], gx2 += r[1] * r[1], ++n;  // at cruise speed
  az /= n, gx /= n;
  EXPECT_NEAR(az, 9.81, 0.1);  // specific force: gravity's reaction, plus a bias of ~0.02
  // Gyro white noise: 8.7e-5 rad/s/sqrt(Hz) x sqrt(200 Hz) = 1.2e-3 rad/s (and the cart's own
  // small rocking).
  const double gyro_std = std::sqrt(gx2 / n - gx * gx);
  EXPECT_GT(gyro_std, 1.0e-3);
  EXPECT_LT(gyro_std, 2.0e-3);
  // Encoders read the distance the cart covered, 0.5 % long (the assumed wheel radius), with
  // a little slip of the driven wheels.
  const auto at = [&](double t, int col) {
    for (const auto& r : truth)
      if (r[0] >= t - 1e-6) return r[col];
    return truth.back()[col];
  };
  const double t0 = 2.0, t1 = odo.back()[0];
  double odo0 = 0, odo1 = 0;
  for (const auto& r : odo) {
    if (r[0] <= t0 + 1e-6) odo0 = r[3];
    odo1 = r[3];
  }
  const double travelled = at(t1, 1) - at(t0, 1);
  EXPECT_GT(travelled, 0.1);
  EXPECT_NEAR((odo1 - odo0) / travelled, 1.005, 0.01);

  // The core on this dataset, chained and with the pose graph (and gravity and the gyro): the
  // wheel odometry starts each pair, the graph holds a consecutive, an odometry, a gyro and skip
  // edges per frame and a gravity edge per frame but the first and last, and it converges.
  for (const std::string mapping : {"chain", "posegraph"}) {
    const std::string proc = dir + "/proc_" + mapping;
    const Outcome p = runCli("process " + out + " --out " + proc + " --mapping " + mapping +
                             (mapping == "posegraph" ? " --gravity --gyro" : ""));
    ASSERT_EQ(p.code, 0) << p.output;
    ASSERT_EQ(runCli("score " + proc + " --truth " + out).code, 0);
    const auto process = nlohmann::json::parse(std::ifstream(proc + "/process.json"));
    const auto report = nlohmann::json::parse(std::ifstream(proc + "/report.json"));
    const int frames = static_cast<int>(process["frames"].size());
    const auto& reg = process["registration"];
    EXPECT_EQ(reg["mapping"], mapping);
    EXPECT_TRUE(reg["used_odometry"].get<bool>());
    EXPECT_TRUE(reg["used_imu"].get<bool>());
    // The gyro bias learnt from the registrations against the simulated unit's.
    const auto imu_truth = nlohmann::json::parse(std::ifstream(out + "/truth/imu.json"));
    Eigen::Vector3d learnt, truth;
    for (int a = 0; a < 3; ++a) {
      learnt[a] = reg["gyro_bias_rad_s"][a].get<double>();
      truth[a] = imu_truth["gyro_bias_rad_s"][a].get<double>();
    }
    std::printf("%s: gyro bias learnt (%.2e %.2e %.2e), true (%.2e %.2e %.2e) rad/s\n", mapping.c_str(), learnt.x(),
                learnt.y(), learnt.z(), truth.x(), truth.y(), truth.z());
    EXPECT_LT((learnt - truth).norm(), 0.5 * truth.norm()) << mapping;
    EXPECT_EQ(process["failed_frames"], 0);
    EXPECT_LT(report["trajectory"]["ate_rmse_m"].get<double>(), 1e-3) << mapping;
    if (mapping == "posegraph") {
      EXPECT_EQ(reg["odometry_edges"], frames - 1);
      // The accelerometer about every frame but the first and last; the map's 'up' within
      // 10 mrad of the first cart frame's z (the cart starts level to a few mrad).
      EXPECT_EQ(reg["gravity_edges"], frames - 2);
      const auto& up = reg["graph"]["up_in_map"];
      EXPECT_NEAR(up[2].get<double>(), 1.0, 5e-5);
      EXPECT_LT(std::hypot(up[0].get<double>(), up[1].get<double>()), 0.01);
      EXPECT_GE(reg["skip_edges"].get<int>(), 2 * (frames - 4));
      EXPECT_EQ(reg["graph"]["relative_edges"].get<int>(),
                2 * (frames - 1) + reg["skip_edges"].get<int>());
      EXPECT_TRUE(reg["graph"]["converged"].get<bool>());
      EXPECT_LE(reg["graph"]["final_cost"].get<double>(), reg["graph"]["initial_cost"].get<double>());
      // The gyro between every two frames; its bias, learnt while chaining, needs little more.
      EXPECT_EQ(reg["gyro_edges"], frames - 1);
      for (const char* end : {"gyro_bias_first_rad_s", "gyro_bias_last_rad_s"}) {
        Eigen::Vector3d rest;
        for (int a = 0; a < 3; ++a) rest[a] = reg["graph"][end][a].get<double>();
        EXPECT_LT((learnt + rest - truth).norm(), 0.5 * truth.norm()) << end;
      }
      // The graph as given to the solver, in g2o's format: a vertex per frame, the first fixed,
      // an edge per relative edge; and the edges against the truth by gap.
      std::ifstream g2o(proc + "/pose_graph.g2o");
      std::map<std::string, int> tags;
      for (std::string line; std::getline(g2o, line);) ++tags[line.substr(0, line.find(' '))];
      EXPECT_EQ(tags["VERTEX_SE3:QUAT"], frames);
      EXPECT_EQ(tags["FIX"], 1);
      EXPECT_EQ(tags["EDGE_SE3:QUAT"], reg["graph"]["relative_edges"].get<int>());
      EXPECT_EQ(tags["#"], 1);
      const Outcome edges = runShell("/usr/bin/python3 " + std::string(SCANBENCH_SOURCE_DIR) +
                                     "/scripts/edge_errors.py " + proc + " " + out);
      ASSERT_EQ(edges.code, 0) << edges.output;
      // Per kind and gap: "kind gap edges chi2 | means | rms"; the consecutive registrations'
      // errors a few tens of um and urad, their chi^2 finite.
      std::map<std::pair<std::string, int>, int> counted;
      std::istringstream rows(edges.output);
      std::string row;
      std::getline(rows, row);  // header
      while (std::getline(rows, row)) {
        std::istringstream f(row);
        std::string kind;
        int gap = 0, n = 0;
        double chi2 = -1;
        f >> kind >> gap >> n >> chi2;
        ASSERT_FALSE(f.fail()) << row;
        counted[{kind, gap}] = n;
        EXPECT_TRUE(std::isfinite(chi2) && chi2 >= 0) << row;
        if (kind == "registration" && gap == 1) {
          std::string bar;
          std::vector<double> rms(6);
          double mean;
          f >> bar;
          for (int k = 0; k < 6; ++k) f >> mean;
          f >> bar;
          for (double& v : rms) f >> v;
          ASSERT_FALSE(f.fail()) << row;
          for (double v : rms) EXPECT_TRUE(v > 0.01 && v < 500) << row;
        }
      }
      EXPECT_EQ((counted[{"odometry", 1}]), frames - 1);
      EXPECT_EQ((counted[{"registration", 1}]), frames - 1);
      EXPECT_GT((counted[{"registration", 4}]), 0);
    }
  }
  // The pose graph's options without the pose graph: refused by name, not ignored.
  for (const char* option : {"--gravity", "--gyro", "--posegraph-span 6", "--gyro-bias-walk 1e-6"})
    expectCleanFailure(runCli("process " + out + " --out " + dir + "/chain_with_graph_option " + option),
                       dir + "/chain_with_graph_option", {std::string(option).substr(0, std::string(option).find(' ')),
                                                          "--mapping posegraph"});
  // The gyroscope's datasheet without its edges: refused, not ignored.
  expectCleanFailure(runCli("process " + out + " --out " + dir + "/gyro_noise_without_gyro --mapping posegraph "
                            "--gyro-noise-density 1e-5"),
                     dir + "/gyro_noise_without_gyro", {"--gyro-noise-density", "with --gyro only"});
}

TEST(Cli, CamerasAtTheirOwnFrameRatesAreSimulatedAndRegisteredTogether) {
  const std::string dir = testing::tempDir("cli_rates");
  const std::string path = writeScenario(dir, "rates.yaml", R"(seed: 5
world: {length_m: 2.0, first_joint_x_m: 100, ballast_stones_per_m2: 250}
cameras: {fps: 5}
sensor: {color: false}
)");
  // Rates a Kinect v2 cannot keep together, and a camera the rig does not have: exit 2.
  expectCleanFailure(runCli("simulate " + path + " --out " + dir + "/bad --set cameras.fps=[5,4]"), dir + "/bad",
                     {"rates.yaml", "cameras.fps", "30/n"});
  expectCleanFailure(runCli("simulate " + path + " --out " + dir + "/bad --set cameras[2].fps=2"), dir + "/bad",
                     {"cameras[2].fps", "2 cameras"});
  // cam0 at 5 FPS, cam1 at 2: together every second, each alone in between.
  const std::string out = dir + "/ds";
  const Outcome o = runCli("simulate " + path + " --out " + out + " --set cameras[1].fps=2");
  ASSERT_EQ(o.code, 0) << o.output;
  const TumDatasetReader reader(out);
  std::array<int, 2> frames = {0, 0};
  int both = 0;
  for (std::size_t i = 0; i < reader.size(); ++i) {
    const auto& m = reader.members(i);
    for (const RigMember& r : m) ++frames[r.camera];
    both += m.size() == 2;
    if (m.size() == 2) {
      EXPECT_NEAR(reader.files(i, 0).t_depth, reader.files(i, 1).t_depth, 1e-9);
    }
  }
  ASSERT_GT(frames[0], 20);
  EXPECT_NEAR(double(frames[0]) / frames[1], 2.5, 0.2);
  EXPECT_NEAR(both, frames[1] / 2.0, 1.0);  // every second frame of cam1 falls on one of cam0's
  EXPECT_EQ(reader.size(), std::size_t(frames[0] + frames[1] - both));
  // Registered: each camera to its own previous frame, jointly where both captured.
  for (const std::string mapping : {"chain", "posegraph"}) {
    const std::string proc = dir + "/proc_" + mapping;
    const Outcome p = runCli("process " + out + " --out " + proc + " --mapping " + mapping);
    ASSERT_EQ(p.code, 0) << p.output;
    ASSERT_EQ(runCli("score " + proc + " --truth " + out).code, 0);
    const auto process = nlohmann::json::parse(std::ifstream(proc + "/process.json"));
    const auto report = nlohmann::json::parse(std::ifstream(proc + "/report.json"));
    EXPECT_EQ(process["failed_frames"], 0) << mapping;
    EXPECT_EQ(process["frames"].size(), reader.size());
    EXPECT_LT(report["trajectory"]["ate_rmse_m"].get<double>(), 1e-3) << mapping;
    // Failures are counted of the rig frames, the metrics of camera 0's poses.
    EXPECT_EQ(report["trajectory"]["frames"], reader.size());
    EXPECT_EQ(report["trajectory"]["poses"], frames[0]);
    EXPECT_EQ(readTumTrajectory(proc + "/cam1/trajectory.txt").size(), std::size_t(frames[1]));
    // cam1's own trajectory against its truth, too.
    const TrajectoryMetrics m1 = evaluateTrajectory(readTumTrajectory(proc + "/cam1/trajectory.txt"), reader.groundTruth(1));
    EXPECT_LT(m1.ate_rmse_m, 1e-3) << mapping;
    // Each camera's tiles stay open while it is still to come back to them.
    EXPECT_EQ(process["map_reopened_voxels"], 0) << mapping;
  }
  // The map streamed as its tiles are finished (no margin, so this short run finishes many) is
  // the map kept whole, point for point and in its order.
  PipelineOptions po;
  po.map_tile_margin_m = 0.0;
  const RunResult whole = processRun(reader, po);
  std::vector<MapPoint> streamed;
  int batches = 0;
  const RunResult s = processRun(reader, po, nullptr, {}, [&](const std::vector<MapPoint>& p) {
    streamed.insert(streamed.end(), p.begin(), p.end());
    ++batches;
  });
  EXPECT_TRUE(s.map.empty());
  EXPECT_GE(batches, 3);  // tiles finished twice or more before the end, then the rest
  EXPECT_EQ(whole.map_reopened_voxels, 0u);
  EXPECT_EQ(s.map_points, whole.map.size());
  EXPECT_EQ(whole.map_points, whole.map.size());
  ASSERT_EQ(streamed.size(), whole.map.size());
  for (std::size_t i = 0; i < streamed.size(); ++i) {
    ASSERT_EQ(streamed[i].position, whole.map[i].position) << i;
    ASSERT_EQ(streamed[i].observations, whole.map[i].observations) << i;
    ASSERT_EQ(streamed[i].frames, whole.map[i].frames) << i;
  }
}

TEST(Cli, MissingPartsCountAsObservedWhereTheirPlaceIsSeen) {
  // The rig looks at each rail from the gauge side: a gauge-side spike's place and a joint
  // bolt's nut are in view, a field-side spike's place is behind the railhead.
  const std::string dir = testing::tempDir("cli_observed");
  const std::string path = writeScenario(dir, "o.yaml", R"(seed: 2
world: {type: rail, length_m: 3, first_joint_x_m: 1.5}
vehicle: {speed_mps: 0.2}
sensor: {color: false, model: gaussian}
defects:
  missing_spikes:
    - {tie: 3, rail: left, spike: gauge}
    - {tie: 4, rail: left, spike: field}
  missing_bolts:
    - {joint: 0, rail: left, bolt: 1}
)");
  ASSERT_EQ(runCli("simulate " + path + " --out " + dir + "/d").code, 0);
  const auto truth = nlohmann::json::parse(std::ifstream(dir + "/d/truth/defects.json"))["defects"];
  ASSERT_EQ(truth.size(), 3u);
  for (const auto& d : truth) {
    const bool field = d.value("spike", 0) == 1;
    if (field) {
      EXPECT_EQ(d["observed_frames"].get<int>(), 0) << d;
    } else {
      EXPECT_GT(d["observed_frames"].get<int>(), 3) << d;
    }
    if (d["type"] == "missing_bolt") {
      EXPECT_GT(d["length_m"].get<double>(), 0.05);
    }
  }
}

TEST(Cli, RailheadReliabilityExperimentWritesItsTable) {
  const std::string dir = testing::tempDir("cli_railhead");
  const std::string path = writeScenario(dir, "t.yaml", R"(seed: 20
world: {type: rail, length_m: 3, first_joint_x_m: 100}
vehicle: {speed_mps: 0.2}
sensor: {color: false, model: gaussian}
)");
  const Outcome o = runCli("experiment railhead-reliability --scenario " + path + " --out " + dir + "/out --runs 2");
  ASSERT_EQ(o.code, 0) << o.output;
  for (const char* f : {"railhead_reliability.csv", "railhead_reliability.png", "summary.json"})
    EXPECT_TRUE(std::filesystem::exists(dir + "/out/" + f)) << f;
  EXPECT_FALSE(std::filesystem::exists(dir + "/out/run0"));  // the frames are not kept
  const auto summary = nlohmann::json::parse(std::ifstream(dir + "/out/summary.json"));
  for (const char* section : {"left", "centre", "right", "whole"}) {
    // Millimetre-level: the map's deviations from the true railhead, not a failed alignment.
    EXPECT_GT(summary[section]["mean_std_mm"].get<double>(), 0.1) << section;
    EXPECT_LT(summary[section]["mean_std_mm"].get<double>(), 3.0) << section;
  }
  expectCleanFailure(runCli("experiment railhead-reliability --scenario " + path + " --out " + dir + "/bad --runs 1"),
                     dir + "/bad", {"--runs"});
}

std::string fileText(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
}

TEST(Cli, SimulatedBagProcessesLikeItsDatasetAndConvertsBack) {
  // Millimetre depth (kinect2_bridge's 16UC1) in both, so that the two carry the same frames.
  const std::string dir = testing::tempDir("cli_rosbag");
  const std::string path = writeScenario(dir, "bag.yaml", R"(seed: 5
world: {length_m: 2.0, first_joint_x_m: 100, ballast_stones_per_m2: 250}
output: {depth_scale: 1000}
)");
  ASSERT_EQ(runCli("simulate " + path + " --out " + dir + "/tum").code, 0);
  // A dataset's depth is PNG whatever the bag's encoding would be: the option is refused there.
  expectCleanFailure(runCli("simulate " + path + " --out " + dir + "/bad --depth-encoding 32FC1"), dir + "/bad",
                     {"--depth-encoding", "--format rosbag", "output.exr"});
  const Outcome b = runCli("simulate " + path + " --out " + dir + "/bag --format rosbag");
  ASSERT_EQ(b.code, 0) << b.output;
  EXPECT_TRUE(std::filesystem::exists(dir + "/bag/run.bag"));
  EXPECT_FALSE(std::filesystem::exists(dir + "/bag/cam0/depth"));  // the frames are in the bag
  const Outcome pt = runCli("process " + dir + "/tum --out " + dir + "/p_tum");
  ASSERT_EQ(pt.code, 0) << pt.output;
  const Outcome pb = runCli("process " + dir + "/bag/run.bag --out " + dir + "/p_bag");
  ASSERT_EQ(pb.code, 0) << pb.output;
  for (const char* f : {"cam0/trajectory.txt", "cam1/trajectory.txt", "map.ply"})
    EXPECT_EQ(fileText(dir + "/p_tum/" + f), fileText(dir + "/p_bag/" + f)) << f;
  // The bag's ground truth gives trajectory metrics, as the dataset's does.
  const auto report = nlohmann::json::parse(std::ifstream(dir + "/p_bag/report.json"));
  EXPECT_LT(report["trajectory"]["ate_rmse_m"].get<double>(), 0.002);
  // ROS's own reader (python3-rosbag) reads it: the topics, their types, the depth's encoding.
  {
    const std::string script = dir + "/read_bag.py";
    std::ofstream(script) << "import sys, rosbag\n"
                             "b = rosbag.Bag(sys.argv[1])\n"
                             "for t, v in sorted(b.get_type_and_topic_info().topics.items()):\n"
                             "    print(t, v.msg_type, v.message_count)\n"
                             "for _, m, _ in b.read_messages(topics=['/cam1/sd/image_depth']):\n"
                             "    print('depth', m.encoding, m.width, m.height, len(m.data))\n"
                             "    break\n";
    const Outcome read = runShell("/usr/bin/python3 " + script + " " + dir + "/bag/run.bag");
    EXPECT_EQ(read.code, 0) << read.output;
    const std::string& out = read.output;
    const int frames = report["trajectory"]["poses"].get<int>();
    for (const std::string& line :
         {"/cam0/sd/image_depth sensor_msgs/Image " + std::to_string(frames),
          "/cam1/hd/image_color/compressed sensor_msgs/CompressedImage " + std::to_string(frames),
          "/cam0/sd/camera_info sensor_msgs/CameraInfo " + std::to_string(frames),
          "/cam1/groundtruth geometry_msgs/PoseStamped " + std::to_string(frames),
          std::string("/scanbench/calibration std_msgs/String 1"), std::string("/cart/imu sensor_msgs/Imu "),
          std::string("depth 16UC1 512 424 434176")})
      EXPECT_NE(out.find(line), std::string::npos) << line << "\n" << out;
  }
  // The truth files beside the bag score it.
  const Outcome sc = runCli("score " + dir + "/p_bag --truth " + dir + "/bag");
  EXPECT_EQ(sc.code, 0) << sc.output;
  // Back to a dataset: the same frames, so the same trajectory.
  const Outcome cv = runCli("convert " + dir + "/bag/run.bag --out " + dir + "/back");
  ASSERT_EQ(cv.code, 0) << cv.output;
  ASSERT_EQ(runCli("process " + dir + "/back --out " + dir + "/p_back").code, 0);
  EXPECT_EQ(fileText(dir + "/p_tum/cam0/trajectory.txt"), fileText(dir + "/p_back/cam0/trajectory.txt"));
  // Bad input: a bag that is not one, exit 2 naming it, nothing written.
  std::ofstream(dir + "/broken.bag") << "#ROSBAG V2.0\ngarbage";
  expectCleanFailure(runCli("process " + dir + "/broken.bag --out " + dir + "/p_broken"), dir + "/p_broken",
                     {dir + "/broken.bag"});
  expectCleanFailure(runCli("convert " + dir + "/broken.bag --out " + dir + "/c_broken"), dir + "/c_broken",
                     {dir + "/broken.bag"});
}

TEST(Cli, RecordWithoutLibfreenect2SaysSoAndWritesNothing) {
  if (haveFreenect2()) GTEST_SKIP() << "built with libfreenect2: recording needs a device";
  const std::string dir = testing::tempDir("cli_record");
  expectCleanFailure(runCli("record --out " + dir + "/rec --frames 3"), dir + "/rec",
                     {"without libfreenect2", "SCANBENCH_WITH_FREENECT2"});
}

TEST(Cli, ProcessesARecordingInTheRealTumLayout) {
  // One 640x480 camera laid out as TUM's freiburg recordings are (rgb/, depth/, the index files
  // and the ground truth at the top, no calibration file), depth in millimetres, the
  // intrinsics in a ROS camera_info YAML.
  const std::string dir = testing::tempDir("cli_realtum");
  const std::string path = writeScenario(dir, "vga.yaml", R"(seed: 6
world: {length_m: 2.0, first_joint_x_m: 100, ballast_stones_per_m2: 250}
sensor: {width: 640, height: 480, fx: 460, fy: 460, color: false}
output: {depth_scale: 1000}
)");
  ASSERT_EQ(runCli("simulate " + path + " --out " + dir + "/sim").code, 0);
  namespace fs = std::filesystem;
  const std::string rec = dir + "/freiburg";
  fs::create_directories(rec);
  for (const char* f : {"depth", "rgb", "depth.txt", "rgb.txt", "groundtruth.txt"})
    fs::rename(dir + "/sim/cam0/" + f, rec + "/" + f);
  const RigCalibration calib = readCalibration(dir + "/sim/calibration.yaml");
  const PinholeCamera& k = calib.cameras[0].intrinsics;
  ASSERT_EQ(k.width, 640);
  std::ofstream(dir + "/depth_camera_info.yaml")
      << "image_width: 640\nimage_height: 480\ncamera_matrix: {rows: 3, cols: 3, data: [" << k.fx << ", 0, " << k.cx
      << ", 0, " << k.fy << ", " << k.cy << ", 0, 0, 1]}\ndistortion_model: plumb_bob\n"
      << "distortion_coefficients: {rows: 1, cols: 5, data: [" << k.k1 << ", " << k.k2 << ", " << k.p1 << ", " << k.p2
      << ", " << k.k3 << "]}\n";
  // Without the calibration: a clear error; with it, the core runs and reports its ATE.
  expectCleanFailure(runCli("process " + rec + " --out " + dir + "/p0"), dir + "/p0", {rec, "--intrinsics"});
  const Outcome o = runCli("process " + rec + " --out " + dir + "/p --calibration " + dir +
                           "/depth_camera_info.yaml --depth-scale 1000");
  ASSERT_EQ(o.code, 0) << o.output;
  EXPECT_NE(o.output.find("ATE"), std::string::npos) << o.output;
  const auto report = nlohmann::json::parse(std::ifstream(dir + "/p/report.json"));
  int frames = 0;
  std::ifstream index(rec + "/depth.txt");
  for (std::string line; std::getline(index, line);) frames += !line.empty() && line[0] != '#';
  EXPECT_GE(frames, 8);
  EXPECT_EQ(report["frames"].get<int>(), frames);
  EXPECT_EQ(report["trajectory"]["poses"].get<int>(), frames);
  EXPECT_LT(report["trajectory"]["ate_rmse_m"].get<double>(), 0.003);
  // The wrong scale is caught by what it does to the trajectory, not silently accepted.
  const Outcome wrong = runCli("process " + rec + " --out " + dir + "/p5000 --calibration " + dir +
                               "/depth_camera_info.yaml --truth " + rec + "/groundtruth.txt");
  ASSERT_EQ(wrong.code, 0) << wrong.output;
  const auto r5000 = nlohmann::json::parse(std::ifstream(dir + "/p5000/report.json"));
  EXPECT_GT(r5000["trajectory"]["ate_rmse_m"].get<double>(), 5 * report["trajectory"]["ate_rmse_m"].get<double>());
}

/// A sweep of two short runs (2.5 m, one spike, 3 FPS) at the two speeds given: its file.
std::string writeTwoCaseSweep(const std::string& dir, const std::string& speeds) {
  writeScenario(dir, "base.yaml", R"(seed: 8
world: {length_m: 2.5, first_joint_x_m: 100, ballast_stones_per_m2: 250}
defects:
  raised_spikes:
    - {tie: 2, rail: left, spike: gauge, height_mm: 15}
)");
  return writeScenario(dir, "sweep.yaml", "base: base.yaml\nset: {cameras.fps: 3}\naxes:\n  vehicle.speed_mps: [" +
                                              speeds + "]\n");
}

TEST(Cli, SweepRunsItsGridResumesAndWritesTheSlurmArray) {
  const std::string dir = testing::tempDir("cli_sweep");
  const std::string sweep = writeTwoCaseSweep(dir, "0.2, 0.3");
  const std::string out = dir + "/out";
  // One case alone (what a Slurm array task runs), then the sweep: it runs only the other.
  const Outcome one = runCli("sweep " + sweep + " --out " + out + " --case 1");
  ASSERT_EQ(one.code, 0) << one.output;
  EXPECT_TRUE(std::filesystem::exists(out + "/cases/case_0001/report.json"));
  EXPECT_FALSE(std::filesystem::exists(out + "/cases/case_0000"));
  const Outcome all = runCli("sweep " + sweep + " --out " + out);
  ASSERT_EQ(all.code, 0) << all.output;
  EXPECT_NE(all.output.find("1 done before, 1 to run"), std::string::npos) << all.output;
  std::ifstream csv(out + "/results.csv");
  std::string header, row0, row1;
  std::getline(csv, header);
  std::getline(csv, row0);
  std::getline(csv, row1);
  for (const char* column : {"case,status,vehicle.speed_mps,frames", ",ate_rmse_mm,", ",raised_spike_recall,",
                             ",min_detected_spike_mm,", ",storage_gb_per_km,", ",bandwidth_eq41_mb_s,", ",runtime_s,"})
    EXPECT_NE(header.find(column), std::string::npos) << column << " in " << header;
  EXPECT_EQ(row0.rfind("case_0000,done,0.2,", 0), 0u) << row0;
  EXPECT_EQ(row1.rfind("case_0001,done,0.3,", 0), 0u) << row1;
  // Nothing left to run.
  const Outcome again = runCli("sweep " + sweep + " --out " + out);
  EXPECT_EQ(again.code, 0);
  EXPECT_NE(again.output.find("2 of 2 cases done, 0 failed"), std::string::npos) << again.output;
  // A case of the sweep (one thread, beside another case) is the same run as on its own with
  // two threads, bit for bit.
  const Outcome direct = runCli("--threads 2 run " + dir + "/base.yaml --out " + dir + "/direct --set cameras.fps=3 "
                                "--set vehicle.speed_mps=0.2");
  ASSERT_EQ(direct.code, 0) << direct.output;
  for (const char* f : {"cam0/trajectory.txt", "map.ply", "detections.json"})
    EXPECT_EQ(fileText(out + "/cases/case_0000/" + f), fileText(dir + "/direct/" + f)) << f;
  // Another grid into the same directory, a bad value: exit 2 naming what, nothing run.
  const std::string other = writeScenario(dir, "other.yaml", "base: base.yaml\naxes: {vehicle.speed_mps: [0.3]}\n");
  const Outcome clash = runCli("sweep " + other + " --out " + out);
  EXPECT_EQ(clash.code, 2) << clash.output;
  EXPECT_NE(clash.output.find("another sweep"), std::string::npos) << clash.output;
  const std::string bad = writeScenario(dir, "bad.yaml", "base: base.yaml\naxes: {vehicle.speed_mps: [0.2, 99]}\n");
  expectCleanFailure(runCli("sweep " + bad + " --out " + dir + "/bad_out"), dir + "/bad_out",
                     {"case_0001", "vehicle.speed_mps"});
  // The Slurm array: one task per case, each running its case.
  const Outcome emit = runCli("sweep " + sweep + " --out " + dir + "/slurm --emit-slurm");
  ASSERT_EQ(emit.code, 0) << emit.output;
  const std::string sbatch = fileText(dir + "/slurm/sweep.sbatch");
  EXPECT_NE(sbatch.find("#SBATCH --array=0-1"), std::string::npos) << sbatch;
  EXPECT_NE(sbatch.find("--case \"$SLURM_ARRAY_TASK_ID\""), std::string::npos) << sbatch;
  EXPECT_FALSE(std::filesystem::exists(dir + "/slurm/cases/case_0000/report.json"));
}

TEST(Cli, SweepRunsAsASlurmJobArrayOnASingleNodeSlurm) {
  // A private Slurm on this machine (munged, slurmctld, slurmd under the test's directory).
  const std::string dir = testing::tempDir("cli_slurm");
  const std::string script = std::string(SCANBENCH_SOURCE_DIR) + "/scripts/slurm_localhost";
  const Outcome start = runShell(script + " start " + dir + "/slurm");
  ASSERT_EQ(start.code, 0) << start.output;
  const std::string& started = start.output;
  struct Stop {
    std::string cmd;
    ~Stop() {
      std::system(cmd.c_str());
      unsetenv("SLURM_CONF");
    }
  } stop{script + " stop " + dir + "/slurm > /dev/null 2>&1"};
  const auto at = started.find("SLURM_CONF=");
  ASSERT_NE(at, std::string::npos) << started;
  setenv("SLURM_CONF", started.substr(at + 11, started.find('\n', at) - at - 11).c_str(), 1);
  const std::string sweep = writeTwoCaseSweep(dir, "0.3, 0.35");
  const Outcome o = runCli("sweep " + sweep + " --out " + dir + "/out --slurm");
  ASSERT_EQ(o.code, 0) << o.output;
  EXPECT_NE(o.output.find("Submitted batch job"), std::string::npos) << o.output;
  EXPECT_NE(o.output.find("2 of 2 cases done, 0 failed"), std::string::npos) << o.output;
  int slurm_logs = 0;
  for (const auto& e : std::filesystem::directory_iterator(dir + "/out/logs"))
    slurm_logs += e.path().filename().string().rfind("slurm-", 0) == 0;
  EXPECT_EQ(slurm_logs, 2);  // one per array task
  std::ifstream csv(dir + "/out/results.csv");
  std::string line;
  int done = 0;
  while (std::getline(csv, line)) done += line.find(",done,") != std::string::npos;
  EXPECT_EQ(done, 2);
}

TEST(Cli, ErrorAccumulationExperimentWritesPairAndAccumulatedErrors) {
  const std::string dir = testing::tempDir("cli_erracc");
  const std::string path = writeScenario(dir, "short.yaml", R"(seed: 3
world: {length_m: 2.5, first_joint_x_m: 100, ballast_stones_per_m2: 250}
vehicle: {speed_mps: 0.2}
)");
  const Outcome o = runCli("experiment error-accumulation --out " + dir + "/e --scenario " + path + " --methods ours");
  ASSERT_EQ(o.code, 0) << o.output;
  const auto j = nlohmann::json::parse(std::ifstream(dir + "/e/error_accumulation.json"));
  ASSERT_EQ(j["runs"].size(), 2u);  // chained and through the pose graph
  for (const auto& r : j["runs"]) {
    EXPECT_GT(r["pairs"].get<int>(), 3);
    // Millimetre pairs on this short run; the accumulated error is at least the last pair's
    // share and stays well under a centimetre.
    EXPECT_GT(r["pair_trans_mean_mm"].get<double>(), 0.0);
    EXPECT_LT(r["pair_trans_mean_mm"].get<double>(), 2.0);
    EXPECT_LT(r["max_accumulated_mm"].get<double>(), 10.0);
  }
  std::ifstream csv(dir + "/e/error_accumulation.csv");
  std::string header;
  std::getline(csv, header);
  EXPECT_EQ(header, "method,mapping,frame,distance_m,pair_trans_mm,pair_rot_deg,accumulated_mm,accumulated_deg");
  EXPECT_NE(fileText(dir + "/e/error_accumulation.svg").find("<polyline"), std::string::npos);
  EXPECT_FALSE(std::filesystem::exists(dir + "/e/survey"));
  expectCleanFailure(runCli("experiment error-accumulation --out " + dir + "/bad --scenario " + path +
                            " --methods nonsense"),
                     dir + "/bad", {"nonsense"});
}

/// `frames` noise-free rig frames 5 cm apart (from 0.9 m along a tiny track `length_m` long,
/// 0.5 s apart) with their true poses, a dataset as `simulate` writes; with `cart_streams`
/// also the cart's truth and its wheel odometry (0.5 % long). From frame `drop_from` on, the
/// cart is `drop_m` lower (a lurch no motion prior foresees).
std::string noiseFreeDataset(const std::string& dir, int frames = 6, double length_m = 2.5, bool cart_streams = false,
                             int drop_from = -1, double drop_m = 0.0) {
  const World rail = buildRailWorld(testing::tinyTrack(length_m));
  const RigCalibration rig = testing::railRig(rail);
  KinectV2Options ko;
  ko.model = "gaussian";
  ko.noise = false;
  const KinectV2Model sensor{ko};
  const RayCaster caster(rail.mesh);
  Trajectory cart;
  TumDatasetWriter writer(dir, rig);
  for (int k = 0; k < frames; ++k) {
    Eigen::Isometry3d T = testing::cartAt(rail, 0.9 + 0.05 * k);
    if (drop_from >= 0 && k >= drop_from) T.pretranslate(Eigen::Vector3d(0, 0, -drop_m));
    std::vector<Eigen::Isometry3d> poses;
    for (const auto& c : rig.cameras) poses.push_back(T * c.T_cart_cam);
    writer.write(testing::renderRig(rail, caster, sensor, rig, T, k), &poses);
    cart.push_back({0.5 * k, T});
  }
  writer.finish();
  if (cart_streams) {
    std::filesystem::create_directories(dir + "/cart");
    writeTumTrajectory(dir + "/cart/groundtruth.txt", cart);
    std::ofstream odo(dir + "/cart/odometry.txt");
    for (int k = 0; k < frames; ++k) odo << 0.5 * k << " 0 0 " << 0.05 * k * 1.005 << "\n";
  }
  return dir;
}

/// Six of them: the pair-bias test's.
std::string fiveCmDataset(const std::string& dir) { return noiseFreeDataset(dir); }

TEST(Cli, APeerEndingWithoutOverlapIsAFailedPairNotAnError) {
  // The cart drops 3 cm between frames 2 and 3: the motion prior starts 3 cm above, where the
  // frames still overlap within the coarsest gate (4 cm). PCL's NDT ends without overlap from
  // there (a survey of the 100 m road stopped on such a lurch before): a failed pair, its pose
  // the prior's, and the run goes on. Ours registers it.
  const std::string dir = testing::tempDir("cli_lurch");
  const std::string ds = noiseFreeDataset(dir + "/ds", 5, 2.5, true, 3, 0.03);
  const Trajectory truth = readTumTrajectory(ds + "/cam0/groundtruth.txt");
  const auto step = [](const Trajectory& poses, int k) {
    return Eigen::Vector3d((poses[k - 1].T.inverse() * poses[k].T).translation());
  };
  for (const std::string method : {"pcl_ndt", "ours"}) {
    const std::string out = dir + "/" + method;
    const Outcome o = runCli("process " + ds + " --out " + out + " --method " + method);
    ASSERT_EQ(o.code, 0) << o.output;
    const auto process = nlohmann::json::parse(std::ifstream(out + "/process.json"));
    const auto& lurch = process["frames"][3];
    const Trajectory poses = readTumTrajectory(out + "/cam0/trajectory.txt");
    ASSERT_EQ(poses.size(), truth.size());
    const double miss = (step(poses, 3) - step(truth, 3)).norm();
    if (method == "ours") {
      EXPECT_TRUE(lurch["ok"].get<bool>()) << lurch.dump();
      EXPECT_LT(miss, 1e-3);
      continue;
    }
    EXPECT_FALSE(lurch["ok"].get<bool>()) << lurch.dump();
    const std::string failure = lurch["failure"];
    EXPECT_NE(failure.find("without overlap with frame 2"), std::string::npos) << failure;
    EXPECT_NE(failure.find("motion prior"), std::string::npos) << failure;
    EXPECT_NE(o.output.find("frame 3"), std::string::npos) << o.output;
    EXPECT_NEAR(miss, 0.03, 0.005);  // the prior's step: along the track, none of the drop
    EXPECT_TRUE(process["frames"][4]["ok"].get<bool>()) << process["frames"][4].dump();
  }
}

/// The per-pair errors of pair_bias.csv: (gap, frame) -> (baseline m, x error um).
std::map<std::pair<int, int>, std::pair<double, double>> pairErrors(const std::string& csv_path) {
  std::ifstream csv(csv_path);
  std::string line;
  std::getline(csv, line);
  EXPECT_EQ(line, "gap,frame,distance_m,baseline_m,ok,ex_um,ey_um,ez_um,roll_urad,pitch_urad,yaw_urad");
  std::map<std::pair<int, int>, std::pair<double, double>> out;
  while (std::getline(csv, line)) {
    std::vector<double> v;
    std::stringstream ss(line);
    for (std::string cell; std::getline(ss, cell, ',');) v.push_back(std::stod(cell));
    if (v.size() == 11) out[{int(v[0]), int(v[1])}] = {v[3], v[5]};
  }
  return out;
}

TEST(Cli, PairBiasMeasuresEachPairFromItsTruePose) {
  const std::string dir = testing::tempDir("cli_pair_bias");
  const std::string ds = fiveCmDataset(dir + "/ds");
  // Gap -1: each frame with the one before, the pairs of gap 1 registered backwards.
  const Outcome o = runCli("experiment pair-bias " + ds + " --out " + dir + "/b --step 1 --gaps 1 2 -1");
  ASSERT_EQ(o.code, 0) << o.output;
  const auto j = nlohmann::json::parse(std::ifstream(dir + "/b/pair_bias.json"));
  ASSERT_EQ(j["gaps"].size(), 3u);
  EXPECT_EQ(j["gaps"][0]["gap"].get<int>(), -1);
  EXPECT_EQ(j["gaps"][0]["pairs"].get<int>(), 5);
  EXPECT_NEAR(j["gaps"][0]["baseline_m"].get<double>(), 0.05, 1e-6);
  EXPECT_EQ(j["gaps"][1]["pairs"].get<int>(), 5);
  EXPECT_EQ(j["gaps"][2]["pairs"].get<int>(), 4);
  EXPECT_NEAR(j["gaps"][2]["baseline_m"].get<double>(), 0.10, 1e-6);
  // Exact frames: the minimum lies within tens of micrometres and microradians of the truth.
  for (const auto& g : j["gaps"])
    for (int a = 0; a < 6; ++a) EXPECT_LT(std::abs(g["mean"][a].get<double>()), 40.0) << g.dump();
  // Each point where its ray meets its window's plane: on these exact frames much the same.
  ASSERT_EQ(runCli("experiment pair-bias " + ds + " --out " + dir + "/p --step 1 --gaps 1 --plane-points").code, 0);
  const auto p = nlohmann::json::parse(std::ifstream(dir + "/p/pair_bias.json"));
  EXPECT_TRUE(p["plane_points"].get<bool>());
  EXPECT_FALSE(j["plane_points"].get<bool>());
  for (int a = 0; a < 6; ++a) EXPECT_LT(std::abs(p["gaps"][0]["mean"][a].get<double>()), 40.0) << p.dump();
  // A gate too tight for any pair: every pair fails, is counted, and leaves the statistics.
  ASSERT_EQ(runCli("experiment pair-bias " + ds + " --out " + dir + "/f --step 1 --gaps 1 --finest-gate-mm 0.05").code, 0);
  const auto f = nlohmann::json::parse(std::ifstream(dir + "/f/pair_bias.json"));
  ASSERT_EQ(f["gaps"].size(), 1u);
  EXPECT_EQ(f["gaps"][0]["pairs"].get<int>(), 5);
  EXPECT_EQ(f["gaps"][0]["failed"].get<int>(), 5);
  EXPECT_TRUE(f["gaps"][0]["mean"].is_null()) << f.dump();
  EXPECT_TRUE(f["gaps"][0]["baseline_m"].is_null()) << f.dump();
  {
    std::ifstream csv(dir + "/f/pair_bias.csv");
    std::string line;
    int rows = 0;
    for (std::getline(csv, line); std::getline(csv, line); ++rows) {
      std::stringstream ss(line);
      std::string cell;
      for (int k = 0; k < 5; ++k) std::getline(ss, cell, ',');
      EXPECT_EQ(cell, "0") << line;  // the ok column
    }
    EXPECT_EQ(rows, 5);
  }
  // The same frames read with depths 0.1 % short (depth_scale 5005 for 5000): the scene is the
  // true one scaled about the camera, so each motion comes out 0.0999 % short along the track
  // (backwards too: its error then lies forwards).
  const std::string scaled = dir + "/scaled";
  std::filesystem::copy(ds, scaled, std::filesystem::copy_options::recursive);
  RigCalibration calibration = readCalibration(scaled + "/calibration.yaml");
  calibration.depth_scale = 5005.0;
  writeCalibration(scaled + "/calibration.yaml", calibration);
  ASSERT_EQ(runCli("experiment pair-bias " + scaled + " --out " + dir + "/s --step 1 --gaps 1 2 -1").code, 0);
  const auto truth = pairErrors(dir + "/b/pair_bias.csv"), short_ = pairErrors(dir + "/s/pair_bias.csv");
  ASSERT_EQ(truth.size(), 14u);
  ASSERT_EQ(short_.size(), 14u);
  for (const auto& [key, t] : truth) {
    const double sign = key.first < 0 ? 1.0 : -1.0;
    const double expected = sign * (1.0 - 5000.0 / 5005.0) * t.first * 1e6;  // -50 um at 5 cm
    EXPECT_NEAR(short_.at(key).second - t.second, expected, 0.15 * std::abs(expected))
        << "gap " << key.first << " frame " << key.second;
  }
  // The same frames with the cart's truth: it is the reference, and the same poses give the
  // same table.
  const std::string with_cart = noiseFreeDataset(dir + "/cart", 6, 2.5, true);
  ASSERT_EQ(runCli("experiment pair-bias " + with_cart + " --out " + dir + "/c --step 1 --gaps 1 2 -1").code, 0);
  const auto from_cart = pairErrors(dir + "/c/pair_bias.csv");
  ASSERT_EQ(from_cart.size(), truth.size());
  for (const auto& [key, t] : truth) {
    EXPECT_NEAR(from_cart.at(key).first, t.first, 1e-6);
    EXPECT_NEAR(from_cart.at(key).second, t.second, 0.01);
  }
  // The sources from a second recording of the same run (here the one with the cart's truth):
  // a gap of 0 pairs each frame with its own pose, whose minimum is the truth, and gap 1 gives
  // the table above.
  ASSERT_EQ(runCli("experiment pair-bias " + ds + " --source " + with_cart + " --out " + dir + "/two --step 1 --gaps 0 1")
                .code,
            0);
  const auto two = pairErrors(dir + "/two/pair_bias.csv");
  ASSERT_EQ(two.size(), 11u);
  for (const auto& [key, t] : two) {
    if (key.first == 0) {
      EXPECT_NEAR(t.first, 0.0, 1e-9) << "frame " << key.second;
      EXPECT_NEAR(t.second, 0.0, 0.01) << "frame " << key.second;
    } else {
      EXPECT_NEAR(t.second, truth.at(key).second, 0.01) << "gap " << key.first << " frame " << key.second;
    }
  }
  // Bad input: a gap of nothing (without a second recording), a gap beyond the run, a camera
  // it lacks, a second recording with other cameras, no truth.
  expectCleanFailure(runCli("experiment pair-bias " + ds + " --out " + dir + "/bad --gaps 0"), dir + "/bad", {"--gaps"});
  {
    const std::string one_camera = dir + "/one_camera";
    std::filesystem::copy(ds, one_camera, std::filesystem::copy_options::recursive);
    RigCalibration c = readCalibration(one_camera + "/calibration.yaml");
    c.cameras.resize(1);
    writeCalibration(one_camera + "/calibration.yaml", c);
    std::filesystem::remove_all(one_camera + "/cam1");
    expectCleanFailure(runCli("experiment pair-bias " + ds + " --source " + one_camera + " --out " + dir + "/bad --gaps 0"),
                       dir + "/bad", {"--source", one_camera, "1 cameras"});
  }
  expectCleanFailure(runCli("experiment pair-bias " + ds + " --out " + dir + "/bad --gaps 6"), dir + "/bad",
                     {ds, "6 rig frames"});
  expectCleanFailure(runCli("experiment pair-bias " + ds + " --out " + dir + "/bad --gaps 1 -6"), dir + "/bad",
                     {ds, "6 rig frames"});
  expectCleanFailure(runCli("experiment pair-bias " + ds + " --out " + dir + "/bad --camera 2"), dir + "/bad",
                     {"--camera", "2 cameras"});
  for (const char* option : {"--camera -2", "--max-plane-residual-mm 0", "--finest-gate-mm -1"})
    EXPECT_EQ(runCli("experiment pair-bias " + ds + " --out " + dir + "/bad " + option).code, 2) << option;
  EXPECT_FALSE(std::filesystem::exists(dir + "/bad"));
  for (const char* cam : {"cam0", "cam1"}) std::filesystem::remove(scaled + "/" + cam + "/groundtruth.txt");
  expectCleanFailure(runCli("experiment pair-bias " + scaled + " --out " + dir + "/bad"), dir + "/bad",
                     {scaled, "no ground-truth pose"});
}

TEST(Cli, GraphOracleSplitsTheRegistrationsBiasFromTheirNoise) {
  // Eight noise-free rig frames 5 cm apart read with their depths 0.1 % short (depth_scale 5005
  // for 5000): every registration measures its motion 0.0999 % short, a bias shared by every
  // edge of a length. Its mean per length is that bias; less it (debiased) the edges are the
  // truth, so the graph is too, as with exact edges; the bias alone, like the edges as measured,
  // stretches the path short against the truth.
  const std::string dir = testing::tempDir("cli_graph_oracle");
  const std::string ds = noiseFreeDataset(dir + "/ds", 8, 2.5, true);
  RigCalibration calibration = readCalibration(ds + "/calibration.yaml");
  calibration.depth_scale = 5005.0;
  writeCalibration(ds + "/calibration.yaml", calibration);
  const Outcome o = runCli("experiment graph-oracle " + ds + " --out " + dir + "/o --posegraph-span 3 --no-odometry");
  ASSERT_EQ(o.code, 0) << o.output;
  const auto j = nlohmann::json::parse(std::ifstream(dir + "/o/graph_oracle.json"));
  ASSERT_EQ(j["gaps"].size(), 3u);
  for (int g = 0; g < 3; ++g) {
    const auto& row = j["gaps"][g];
    EXPECT_EQ(row["gap"].get<int>(), g + 1);
    EXPECT_EQ(row["edges"].get<int>(), 7 - g);
    const double expected = -(1.0 - 5000.0 / 5005.0) * 0.05 * (g + 1) * 1e6;  // -50 um a 5 cm
    // The pipeline's stopping rule leaves each edge 20-30 um from its minimum.
    EXPECT_NEAR(row["mean"][3].get<double>(), expected, 0.2 * std::abs(expected)) << row.dump();
  }
  const auto& m = j["modes"];
  for (const char* mode : {"measured", "debiased", "bias", "noise", "truth"}) {
    ASSERT_TRUE(m.contains(mode)) << mode;
    EXPECT_EQ(readTumTrajectory(dir + "/o/" + mode + "/cam0/trajectory.txt").size(), 8u) << mode;
  }
  // 0.35 m of path 0.1 % short, aligned about its middle: +-0.17 mm at the ends.
  for (const char* mode : {"measured", "bias"}) {
    EXPECT_NEAR(m[mode]["along_track_drift_percent"].get<double>(), -0.0999, 0.015) << mode;
    EXPECT_GT(m[mode]["ate_mm"].get<double>(), 0.07) << mode;
  }
  // Less their bias, what is left of the edges' error (or independent draws of its spread)
  // moves the path by a few micrometres; exact edges (no wheel, no IMU here) give the truth.
  for (const char* mode : {"debiased", "noise"}) {
    EXPECT_LT(std::abs(m[mode]["along_track_drift_percent"].get<double>()), 0.02) << mode;
    EXPECT_LT(m[mode]["ate_mm"].get<double>(), 0.025) << mode;
  }
  EXPECT_LT(m["truth"]["ate_mm"].get<double>(), 1e-4);
  // Bad input: an unknown mode, a recording without the cart's truth.
  expectCleanFailure(runCli("experiment graph-oracle " + ds + " --out " + dir + "/bad --modes measured drift"),
                     dir + "/bad", {"--modes", "drift"});
  std::filesystem::remove(ds + "/cart/groundtruth.txt");
  expectCleanFailure(runCli("experiment graph-oracle " + ds + " --out " + dir + "/bad"), dir + "/bad",
                     {ds, "cart/groundtruth.txt"});
}

TEST(Cli, ARegistrationBiasMeasuredOnOneRunIsTakenOffAnother) {
  // Two recordings whose frames read 0.1 % short (depth_scale 5005 for 5000), 8 and 11 rig
  // frames on tracks of 2.5 and 3 m: graph-oracle measures the first one's bias per gap
  // (registration_bias.json); the second, processed as a pose graph less that bias, no longer
  // falls short along the track.
  const std::string dir = testing::tempDir("cli_registration_bias");
  const auto shortDepths = [](const std::string& ds) {
    RigCalibration calibration = readCalibration(ds + "/calibration.yaml");
    calibration.depth_scale = 5005.0;
    writeCalibration(ds + "/calibration.yaml", calibration);
    return ds;
  };
  const std::string reference = shortDepths(noiseFreeDataset(dir + "/reference", 8, 2.5, true));
  const std::string run = shortDepths(noiseFreeDataset(dir + "/run", 11, 3.0, true));
  const std::string graph = " --mapping posegraph --posegraph-span 3 --no-odometry";
  Outcome o = runCli("experiment graph-oracle " + reference + " --out " + dir + "/o --posegraph-span 3 --no-odometry "
                     "--modes measured");
  ASSERT_EQ(o.code, 0) << o.output;
  const std::string file = dir + "/o/registration_bias.json";
  const auto bias = nlohmann::json::parse(std::ifstream(file));
  ASSERT_EQ(bias["gaps"].size(), 3u);
  for (int g = 0; g < 3; ++g) {
    const auto& row = bias["gaps"][g];
    EXPECT_EQ(row["gap"].get<int>(), g + 1);
    EXPECT_NEAR(row["baseline_m"].get<double>(), 0.05 * (g + 1), 1e-3) << row.dump();
    const double expected = -(1.0 - 5000.0 / 5005.0) * 0.05 * (g + 1);  // -50 um a 5 cm
    EXPECT_NEAR(row["translation_m"][0].get<double>(), expected, 0.2 * std::abs(expected)) << row.dump();
  }
  const auto metric = [&](const std::string& out, const char* key) {
    return nlohmann::json::parse(std::ifstream(out + "/report.json"))["trajectory"][key].get<double>();
  };
  const auto drift = [&](const std::string& out) { return metric(out, "along_track_drift_percent"); };
  o = runCli("process " + run + " --out " + dir + "/as_measured" + graph);
  ASSERT_EQ(o.code, 0) << o.output;
  EXPECT_NEAR(drift(dir + "/as_measured"), -0.0999, 0.015);
  o = runCli("process " + run + " --out " + dir + "/less_bias" + graph + " --registration-bias " + file);
  ASSERT_EQ(o.code, 0) << o.output;
  EXPECT_LT(std::abs(drift(dir + "/less_bias")), 0.02);
  // 0.16 mm ATE as measured over the 0.5 m, 6 um less the bias.
  EXPECT_LT(metric(dir + "/less_bias", "ate_rmse_m"), 0.2 * metric(dir + "/as_measured", "ate_rmse_m"));
  EXPECT_EQ(nlohmann::json::parse(std::ifstream(dir + "/less_bias/process.json"))["registration"]["bias_corrected_gaps"]
                .get<int>(),
            3);
  // Only the components asked for come off: without x the run falls short as before.
  o = runCli("process " + run + " --out " + dir + "/pitch_only" + graph + " --registration-bias " + file +
             " --registration-bias-axes roll pitch yaw");
  ASSERT_EQ(o.code, 0) << o.output;
  EXPECT_NEAR(drift(dir + "/pitch_only"), -0.0999, 0.015);
  EXPECT_EQ(runCli("process " + run + " --out " + dir + "/bad" + graph + " --registration-bias " + file +
                   " --registration-bias-axes heave").code, 2);
  expectCleanFailure(runCli("process " + run + " --out " + dir + "/bad" + graph + " --registration-bias-axes x"),
                     dir + "/bad", {"--registration-bias-axes", "--registration-bias"});
  // Two files are pooled, each gap weighted by its edges: the same file twice is the file.
  o = runCli("process " + run + " --out " + dir + "/pooled" + graph + " --registration-bias " + file + " " + file);
  ASSERT_EQ(o.code, 0) << o.output;
  EXPECT_EQ(readTumTrajectory(dir + "/pooled/cam0/trajectory.txt").back().T.translation(),
            readTumTrajectory(dir + "/less_bias/cam0/trajectory.txt").back().T.translation());
  // Bad input: other registration settings than the file's, a span beyond its gaps, the
  // chain, a file that is not one.
  expectCleanFailure(runCli("process " + run + " --out " + dir + "/bad" + graph + " --plane-points --registration-bias " + file),
                     dir + "/bad", {file, "plane_points"});
  expectCleanFailure(runCli("process " + run + " --out " + dir + "/bad --mapping posegraph --posegraph-span 4 "
                            "--registration-bias " + file),
                     dir + "/bad", {file, "gap 4"});
  expectCleanFailure(runCli("process " + run + " --out " + dir + "/bad --registration-bias " + file), dir + "/bad",
                     {"--registration-bias", "posegraph"});
  {
    std::ofstream f(dir + "/broken.json");
    f << "{\"registration\": {}, \"gaps\": [";
  }
  expectCleanFailure(runCli("process " + run + " --out " + dir + "/bad" + graph + " --registration-bias " + dir + "/broken.json"),
                     dir + "/bad", {dir + "/broken.json", "malformed JSON"});
}

TEST(Cli, CalibrateExtrinsicsFindsEachMountsPitchAndYawFromTheMotion) {
  // Fourteen noise-free rig frames 5 cm apart along a straight track, with wheel odometry and
  // the cart's truth; the calibration the recording carries is off by tenths of a degree and
  // millimetres. Moving straight along the track shows each camera's pitch and yaw against
  // the travel; the ties' tops, level across the cart, its roll and how high the cameras sit
  // against each other. Nothing shows the rest, which must stay as given.
  const std::string dir = testing::tempDir("cli_extrinsics");
  const std::string ds = noiseFreeDataset(dir + "/ds", 14, 3.2, true);
  const RigCalibration rig = readCalibration(ds + "/calibration.yaml");
  RigCalibration nominal = rig;
  const double deg = M_PI / 180;
  const Eigen::Vector3d turn[2] = {{0.2 * deg, -0.4 * deg, 0.5 * deg}, {-0.3 * deg, 0.3 * deg, -0.35 * deg}};
  const Eigen::Vector3d shift[2] = {{3e-3, -2e-3, 1e-3}, {-1e-3, 4e-3, -3e-3}};
  for (int c = 0; c < 2; ++c) {
    Eigen::Isometry3d& X = nominal.cameras[c].T_cart_cam;
    X.linear() = Eigen::AngleAxisd(turn[c].norm(), turn[c].normalized()).toRotationMatrix() * X.linear();
    X.translation() += shift[c];
  }
  writeCalibration(ds + "/calibration.yaml", nominal);

  const Outcome o = runCli("calibrate-extrinsics " + ds + " --out " + dir + "/x");
  ASSERT_EQ(o.code, 0) << o.output;
  const auto j = nlohmann::json::parse(std::ifstream(dir + "/x/extrinsics.json"));
  EXPECT_EQ(j["pairs"].get<int>(), 12);
  EXPECT_EQ(j["pairs_failed"].get<int>(), 0);
  EXPECT_EQ(j["camera_motions"].get<int>(), 24);
  const RigCalibration refined = readCalibration(dir + "/x/calibration.yaml");
  ASSERT_EQ(j["cameras"].size(), 2u);
  for (int c = 0; c < 2; ++c) {
    SCOPED_TRACE("camera " + std::to_string(c));
    const auto& cj = j["cameras"][c];
    ASSERT_TRUE(cj.contains("error_after")) << cj.dump();
    for (int k = 0; k < 6; ++k) {
      const double before = cj["error_before"][k].get<double>(), after = cj["error_after"][k].get<double>();
      // The truth the command found is the rig's own.
      const double given = k < 3 ? turn[c][k] / deg : shift[c][k - 3] * 1e3;
      EXPECT_NEAR(before, given, k < 3 ? 1e-3 : 1e-3) << "axis " << k;
      const double observed = cj["observed"][k].get<double>();
      if (k < 3) {  // roll, pitch, yaw (deg)
        EXPECT_GT(observed, 0.99) << "axis " << k;
        EXPECT_LT(std::abs(after), 0.03) << "axis " << k;
      } else if (k < 5) {  // x, y: held at the nominal
        EXPECT_LT(observed, 0.01) << "axis " << k;
        EXPECT_NEAR(after, before, 1e-3) << "axis " << k;
      } else {  // z: against the other camera's
        EXPECT_NEAR(observed, 0.5, 0.01);
      }
    }
    // calibration.yaml carries the refined extrinsic.
    const auto& t = cj["refined"]["t_m"];
    const Eigen::Vector3d written = refined.cameras[c].T_cart_cam.translation();
    for (int k = 0; k < 3; ++k) EXPECT_NEAR(written[k], t[k].get<double>(), 1e-9);
    EXPECT_LT(Eigen::AngleAxisd(refined.cameras[c].T_cart_cam.linear().transpose() * rig.cameras[c].T_cart_cam.linear())
                      .angle(),
              Eigen::AngleAxisd(nominal.cameras[c].T_cart_cam.linear().transpose() * rig.cameras[c].T_cart_cam.linear())
                      .angle());
  }
  // Heights: the cameras' against each other (4 mm apart as given), not the rig's own.
  const auto z = [&](int c, const char* when) { return j["cameras"][c][when][5].get<double>(); };
  EXPECT_NEAR(z(0, "error_before") - z(1, "error_before"), 4.0, 1e-3);
  EXPECT_LT(std::abs(z(0, "error_after") - z(1, "error_after")), 0.3);
  EXPECT_NEAR(z(0, "error_after") + z(1, "error_after"), z(0, "error_before") + z(1, "error_before"), 1e-3);
  EXPECT_EQ(j["observed_directions"].get<int>(), 7);
  EXPECT_EQ(j["ground_planes"].get<int>(), 24);
  // Bad input: too few frames for the gap, an option out of range, no such recording.
  expectCleanFailure(runCli("calibrate-extrinsics " + ds + " --out " + dir + "/bad --gap 14"), dir + "/bad",
                     {ds, "14 rig frames"});
  EXPECT_EQ(runCli("calibrate-extrinsics " + ds + " --out " + dir + "/bad --prior-deg 0").code, 2);
  expectCleanFailure(runCli("calibrate-extrinsics " + dir + "/none --out " + dir + "/bad"), dir + "/bad", {dir + "/none"});
}

TEST(Cli, ARigMeasuredByHandIsRefinedFromItsOwnRun) {
  // A simulated survey whose calibration.yaml is the rig's true one off by about 0.5 deg and
  // 5 mm an axis (cameras.extrinsic_error_*), while its frames and truth keep the true mounts.
  const std::string dir = testing::tempDir("cli_hand_rig");
  const std::string path = writeScenario(dir, "rig.yaml", R"(seed: 9
world: {length_m: 2.0, first_joint_x_m: 100}
sensor: {color: false}
cameras: {extrinsic_error_deg: 0.5, extrinsic_error_mm: 5}
)");
  const std::string ds = dir + "/ds";
  ASSERT_EQ(runCli("simulate " + path + " --out " + ds + " --run survey").code, 0);
  const Outcome c = runCli("calibrate-extrinsics " + ds + " --out " + dir + "/cal");
  ASSERT_EQ(c.code, 0) << c.output;
  const auto j = nlohmann::json::parse(std::ifstream(dir + "/cal/extrinsics.json"));
  for (const auto& cj : j["cameras"]) {
    SCOPED_TRACE(cj["camera"].get<std::string>());
    ASSERT_TRUE(cj.contains("error_before")) << cj.dump();
    Eigen::Vector3d turn, shift;
    for (int k = 0; k < 3; ++k) turn[k] = cj["error_before"][k], shift[k] = cj["error_before"][k + 3];
    EXPECT_GT(turn.norm(), 0.1);  // deg
    EXPECT_LT(turn.norm(), 2.5);
    EXPECT_GT(shift.norm(), 0.5);  // mm
    EXPECT_LT(shift.norm(), 25.0);
    for (int k = 0; k < 5; ++k) {
      const double before = cj["error_before"][k], after = cj["error_after"][k];
      if (k < 3) {  // roll (from the ties), pitch and yaw (the motion)
        EXPECT_LT(std::abs(after), 0.05) << "axis " << k;
        EXPECT_LT(std::abs(after), std::abs(before) / 4) << "axis " << k;
      } else {
        EXPECT_NEAR(after, before, 0.01) << "axis " << k;
      }
    }
  }
  const auto z = [&](int c, const char* when) { return j["cameras"][c][when][5].get<double>(); };
  EXPECT_LT(std::abs(z(0, "error_after") - z(1, "error_after")),
            std::abs(z(0, "error_before") - z(1, "error_before")) / 4);
  // The core refining them first, as part of processing the run: the same extrinsics, and a
  // steadier trajectory than with the calibration as given.
  const Outcome given = runCli("process " + ds + " --out " + dir + "/given");
  const Outcome refined = runCli("process " + ds + " --out " + dir + "/refined --refine-extrinsics");
  ASSERT_EQ(given.code, 0) << given.output;
  ASSERT_EQ(refined.code, 0) << refined.output;
  const auto process = nlohmann::json::parse(std::ifstream(dir + "/refined/process.json"));
  EXPECT_TRUE(process["extrinsics"]["refined"].get<bool>());
  EXPECT_EQ(process["extrinsics"]["observed_directions"].get<int>(), 7);
  // The refinement's pre-pass is timed apart from the processing pass's registrations.
  EXPECT_GT(process["timing"]["extrinsics_ms"].get<double>(), 0.0);
  EXPECT_GT(j["timing"]["wall_ms"].get<double>(), 0.0);
  const RigCalibration a = readCalibration(dir + "/cal/calibration.yaml");
  const RigCalibration b = readCalibration(dir + "/refined/refined_calibration.yaml");
  for (int k = 0; k < 2; ++k)
    EXPECT_TRUE(a.cameras[k].T_cart_cam.isApprox(b.cameras[k].T_cart_cam, 1e-12)) << k;
  const auto rpe = [&](const std::string& out) {
    return nlohmann::json::parse(std::ifstream(dir + "/" + out + "/report.json"))["trajectory"]["rpe_trans_rmse_m"]
        .get<double>();
  };
  EXPECT_LT(rpe("refined"), 0.6 * rpe("given"));
  EXPECT_FALSE(std::filesystem::exists(dir + "/given/extrinsics.json"));
}

TEST(Cli, MeshesExperimentWritesTheThreeResolutionsAndScoresThem) {
  const std::string dir = testing::tempDir("cli_meshes");
  const std::string path = writeScenario(dir, "rail.yaml", R"(seed: 5
world: {length_m: 3.0, first_joint_x_m: 100}
sensor: {color: false}
)");
  const Outcome o = runCli("experiment meshes --out " + dir + "/m --scenario " + path);
  ASSERT_EQ(o.code, 0) << o.output;
  const auto j = nlohmann::json::parse(std::ifstream(dir + "/m/meshes.json"));
  ASSERT_EQ(j["meshes"].size(), 3u);
  std::vector<double> rms;
  for (const auto& m : j["meshes"]) {
    const std::string name = m["mesh"];
    EXPECT_GT(m["triangles"].get<int>(), 10) << name;
    EXPECT_TRUE(std::filesystem::exists(dir + "/m/mesh_" + name + ".ply")) << name;
    EXPECT_FALSE(cv::imread(dir + "/m/mesh_" + name + ".png").empty()) << name;
    rms.push_back(m["accuracy"]["rms_mm"].get<double>());
  }
  // The 1 mm mesh covers one metre; the finer the cells, the closer the surface (a 50 cm cell's
  // top is the whole track's, rail and ballast alike).
  EXPECT_EQ(j["meshes"][2]["mesh"], "1mm");
  EXPECT_NEAR(j["meshes"][2]["x1_m"].get<double>() - j["meshes"][2]["x0_m"].get<double>(), 1.0, 0.01);
  EXPECT_LT(rms[2], rms[1]);
  EXPECT_LT(rms[1], rms[0]);
  EXPECT_LT(rms[2], 5.0);
  std::printf("mesh rms 500 / 10 / 1 mm cells: %.2f / %.2f / %.2f mm\n", rms[0], rms[1], rms[2]);
  EXPECT_FALSE(std::filesystem::exists(dir + "/m/data/cam0"));  // the frames go, the truth stays
  EXPECT_TRUE(std::filesystem::exists(dir + "/m/data/truth/world.json"));
  expectCleanFailure(runCli("experiment meshes --out " + dir + "/bad --scenario " + dir + "/none.yaml"), dir + "/bad",
                     {"none.yaml"});
}

TEST(Cli, RoadRoughnessExperimentScoresEachClass) {
  const std::string dir = testing::tempDir("cli_roughness");
  const std::string path = writeScenario(dir, "road.yaml", R"(seed: 5
world: {type: road, length_m: 4}
vehicle: {speed_mps: 0.4}
cameras: {fps: 5}
)");
  const Outcome o = runCli("experiment road-roughness --out " + dir + "/r --scenario " + path + " --classes C");
  ASSERT_EQ(o.code, 0) << o.output;
  std::ifstream csv(dir + "/r/road_roughness.csv");
  std::string line;
  std::getline(csv, line);
  EXPECT_EQ(line, "class,path,iri_m_per_km,truth_iri_m_per_km,error_percent,profile_rms_error_mm,plane_a_m,plane_b,"
                  "plane_c,ate_mm");
  const auto j = nlohmann::json::parse(std::ifstream(dir + "/r/road_roughness.json"));
  ASSERT_EQ(j["runs"].size(), 1u);
  const auto& r = j["runs"][0]["roughness"];
  for (const char* side : {"left", "right"}) {
    const std::string s = side;
    EXPECT_GT(r["truth_iri_" + s + "_m_per_km"].get<double>(), 1.0) << s;
    EXPECT_LT(std::abs(r["iri_" + s + "_error_percent"].get<double>()), 5.0) << s;
    EXPECT_LT(r["profile_" + s + "_rms_error_mm"].get<double>(), 1.0) << s;
  }
  EXPECT_NE(fileText(dir + "/r/C/profiles.svg").find("<polyline"), std::string::npos);
  EXPECT_NE(fileText(dir + "/r/road_roughness.svg").find("<polyline"), std::string::npos);
  EXPECT_FALSE(std::filesystem::exists(dir + "/r/C/data/cam0"));  // the frames go, the truth stays
  EXPECT_TRUE(std::filesystem::exists(dir + "/r/C/data/truth/road_profile.csv"));
  expectCleanFailure(runCli("experiment road-roughness --out " + dir + "/bad --scenario " + path + " --classes Q"),
                     dir + "/bad", {"iso_class"});
}

TEST(Cli, EndToEndRunWritesTheContractedOutputs) {
  const std::string dir = testing::tempDir("cli_e2e");
  const std::string path = writeScenario(dir, "short.yaml", R"(seed: 4
world: {length_m: 3.2, first_joint_x_m: 100, ballast_stones_per_m2: 250}
defects:
  raised_spikes:
    - {tie: 2, rail: left, spike: gauge, height_mm: 18}
)");
  const std::string out = dir + "/run";
  const Outcome o = runCli("run " + path + " --out " + out);
  ASSERT_EQ(o.code, 0) << o.output;
  for (const char* f : {"report.json", "map.ply", "cam0/trajectory.txt", "cam1/trajectory.txt",
                        "survey/calibration.yaml", "survey/cam0/depth.txt", "inspection/cam1/rgb.txt",
                        "inspection/cam0/groundtruth.txt", "inspection/truth/defects.json",
                        "inspection/cart/groundtruth.txt"})
    EXPECT_TRUE(std::filesystem::exists(out + "/" + f)) << f;
  const auto report = nlohmann::json::parse(std::ifstream(out + "/report.json"));
  for (const char* k : {"ate_rmse_m", "rpe_trans_rmse_m", "drift_percent"})
    EXPECT_TRUE(report["trajectory"].contains(k)) << k;
  for (const char* k : {"precision", "recall", "f1", "truth", "detected"})
    EXPECT_TRUE(report["defects"].contains(k)) << k;
  for (const char* k : {"sim_frames_per_s", "registration_ms_per_frame"})
    EXPECT_TRUE(report["timing"].contains(k)) << k;
  // Properties of this short run: millimetre trajectory, the one spike found, nothing else.
  EXPECT_LT(report["trajectory"]["ate_rmse_m"].get<double>(), 0.003);
  EXPECT_EQ(report["trajectory"]["failed_frames"].get<int>(), 0);
  EXPECT_EQ(report["defects"]["truth"].size(), 1u);
  EXPECT_DOUBLE_EQ(report["defects"]["recall"].get<double>(), 1.0);
  EXPECT_DOUBLE_EQ(report["defects"]["precision"].get<double>(), 1.0);

  // Ours on the same inspection run against the same prior map: the spike found and typed,
  // nothing else, the changed points red in changes.ply; the same detections bit for bit again.
  std::string ours_detections[2];
  for (int k = 0; k < 2; ++k) {
    const std::string proc = dir + "/ours" + std::to_string(k);
    const Outcome p = runCli("process " + out + "/inspection --prior-map " + out + "/map.ply --inspection ours --out " + proc);
    ASSERT_EQ(p.code, 0) << p.output;
    ASSERT_EQ(runCli("score " + proc + " --truth " + out + "/inspection").code, 0);
    const auto r = nlohmann::json::parse(std::ifstream(proc + "/report.json"));
    EXPECT_DOUBLE_EQ(r["defects"]["recall"].get<double>(), 1.0);
    EXPECT_DOUBLE_EQ(r["defects"]["precision"].get<double>(), 1.0);
    EXPECT_DOUBLE_EQ(r["defects"]["by_type"]["raised_spike"]["recall"].get<double>(), 1.0);
    EXPECT_EQ(r["defects"]["detected"][0]["type"], "raised_spike");
    EXPECT_NEAR(r["defects"]["detected"][0]["height_mm"].get<double>(), 18.0, 4.0);
    std::ifstream d(proc + "/detections.json");
    ours_detections[k].assign(std::istreambuf_iterator<char>(d), {});
    const std::vector<MapPoint> changes = readPly(proc + "/changes.ply");
    EXPECT_GE(std::count_if(changes.begin(), changes.end(),
                            [](const MapPoint& m) { return m.rgb[0] == 255 && m.rgb[1] == 0 && m.rgb[2] == 0; }),
              8);
  }
  EXPECT_EQ(ours_detections[0], ours_detections[1]);

  // Localised in parts of the prior read as the frames need them (anew at every frame, or once
  // whole) and compared with it in batches (several on this short run, or one): the same poses
  // bit for bit, the same map, the same detections.
  {
    const std::unique_ptr<FrameSource> source = openFrameSource(out + "/inspection");
    const PriorMap prior = PriorMap::open(out + "/map.ply");
    PipelineOptions whole;
    whole.change_method = "ours";
    whole.prior_window_m = 1000;
    whole.batches.batch_points = std::size_t{1} << 40;
    whole.map_tile_margin_m = 0.0;  // tiles finished soon after the cameras pass: batches on 3 m
    PipelineOptions parts = whole;
    parts.prior_window_m = 0;
    parts.batches.batch_points = 500;  // the cameras reach 1.2 m: little is out of reach before the end
    parts.batches.cell_m = 0.25;
    parts.batches.context_m = 0.25;
    const RunResult a = processRun(*source, whole, &prior), b = processRun(*source, parts, &prior);
    EXPECT_EQ(a.prior_loads, 1u);
    EXPECT_GT(b.prior_loads, a.cart.size() / 2);
    EXPECT_EQ(a.change_batches, 1u);
    EXPECT_GE(b.change_batches, 3u);
    ASSERT_EQ(a.cart.size(), b.cart.size());
    for (std::size_t i = 0; i < a.cart.size(); ++i) ASSERT_TRUE(a.cart[i].T.matrix() == b.cart[i].T.matrix()) << i;
    EXPECT_EQ(a.map_points, a.map.size());
    EXPECT_EQ(b.map_points, a.map_points);
    ASSERT_EQ(a.detections.size(), 1u);
    ASSERT_EQ(b.detections.size(), a.detections.size());
    EXPECT_EQ(b.detections[0].type, a.detections[0].type);
    EXPECT_LT((b.detections[0].position - a.detections[0].position).norm(), 0.002);
  }

  // score re-scores the same directory to the same figures.
  const Outcome s = runCli("score " + out + " --truth " + out + "/inspection");
  ASSERT_EQ(s.code, 0) << s.output;
  const auto rescored = nlohmann::json::parse(std::ifstream(out + "/report.json"));
  EXPECT_EQ(rescored["trajectory"]["ate_rmse_m"], report["trajectory"]["ate_rmse_m"]);
  EXPECT_EQ(rescored["defects"]["f1"], report["defects"]["f1"]);

  // report.html: self-contained (no script, nothing fetched), and headless Chromium renders
  // its tables, plots and the changes' view.
  const std::string html = fileText(out + "/report.html");
  for (const char* part : {"<svg", "<table>", "data:image/png;base64,", "Trajectory", "Defects", "raised_spike"})
    EXPECT_NE(html.find(part), std::string::npos) << part;
  for (const char* absent : {"<script", "src=\"http", "href=\"http", "url(http", "<link"})
    EXPECT_EQ(html.find(absent), std::string::npos) << absent;
  const std::string shot = dir + "/report.png";
  {
    const std::string chromium = "chromium --headless --no-sandbox --disable-gpu --disable-dev-shm-usage "
                                 "--user-data-dir=" + dir + "/chromium-profile ";
    const Outcome dom = runShell(chromium + "--dump-dom file://" + out + "/report.html 2>/dev/null");
    ASSERT_EQ(dom.code, 0) << "chromium --dump-dom failed";
    const std::string& rendered = dom.output;
    EXPECT_NE(rendered.find("<svg"), std::string::npos);
    EXPECT_NE(rendered.find("ATE RMSE (mm)"), std::string::npos);
    ASSERT_EQ(std::system((chromium + "--window-size=1200,3000 --screenshot=" + shot + " file://" + out +
                           "/report.html > /dev/null 2>&1").c_str()),
              0);
    const cv::Mat png = cv::imread(shot, cv::IMREAD_COLOR);
    ASSERT_FALSE(png.empty());
    // Not a blank page: the plots' lines and the changes' view leave many distinct colours.
    std::set<int> colours;
    for (int y = 0; y < png.rows; y += 3)
      for (int x = 0; x < png.cols; x += 3) {
        const cv::Vec3b c = png.at<cv::Vec3b>(y, x);
        colours.insert(c[0] << 16 | c[1] << 8 | c[2]);
      }
    EXPECT_GT(colours.size(), 50u);
  }

  // A second run with the same seed writes bit-identical trajectories and maps.
  const std::string again = dir + "/again";
  ASSERT_EQ(runCli("run " + path + " --out " + again).code, 0);
  for (const char* f : {"cam0/trajectory.txt", "map.ply", "inspection/cam0/depth/", "detections.json"}) {
    const std::string a = out + "/" + f, b = again + "/" + f;
    if (std::filesystem::is_directory(a)) {
      for (const auto& e : std::filesystem::directory_iterator(a)) {
        std::ifstream fa(e.path(), std::ios::binary), fb(b + e.path().filename().string(), std::ios::binary);
        EXPECT_TRUE(std::equal(std::istreambuf_iterator<char>(fa), {}, std::istreambuf_iterator<char>(fb)))
            << e.path();
        break;  // one frame is enough here
      }
      continue;
    }
    std::ifstream fa(a, std::ios::binary), fb(b, std::ios::binary);
    const std::string sa((std::istreambuf_iterator<char>(fa)), {}), sb((std::istreambuf_iterator<char>(fb)), {});
    EXPECT_FALSE(sa.empty()) << f;
    EXPECT_EQ(sa, sb) << f;
  }
}

TEST(Cli, DepthPrecisionExperimentWritesItsTableAndPlot) {
  const std::string dir = testing::tempDir("cli_precision");
  const Outcome ok = runCli("experiment depth-precision --out " + dir + "/out --frames 60 --distances 0.6 1.0 --keep-frames");
  ASSERT_EQ(ok.code, 0) << ok.output;
  std::ifstream csv(dir + "/out/depth_precision.csv");
  std::string header, row;
  std::getline(csv, header);
  EXPECT_EQ(header, "distance_m,std_mm,mean_error_mm,frames");
  std::vector<std::vector<double>> rows;
  while (std::getline(csv, row)) {
    std::vector<double> v;
    std::stringstream ss(row);
    for (std::string cell; std::getline(ss, cell, ',');) v.push_back(std::stod(cell));
    rows.push_back(v);
  }
  ASSERT_EQ(rows.size(), 2u);
  // At 0.6 m the reference plate's std lies in the thesis's band, 1.23 +- 0.3 mm; every frame
  // of a square plate is valid.
  EXPECT_DOUBLE_EQ(rows[0][0], 0.6);
  EXPECT_GT(rows[0][1], 0.93);
  EXPECT_LT(rows[0][1], 1.53);
  EXPECT_EQ(rows[0][3], 60);
  EXPECT_TRUE(std::filesystem::exists(dir + "/out/depth_precision.png"));
  // The kept frames are a dataset anyone can read.
  const TumDatasetReader frames(dir + "/out/d0.60");
  EXPECT_EQ(frames.size(), 60u);
  expectCleanFailure(runCli("experiment depth-precision --out " + dir + "/bad --distances 0.3"), dir + "/bad",
                     {"--distances", "0.5..4.5"});
}

TEST(Cli, CalibrateNoiseFitsTheCoefficientsOfATable) {
  const std::string dir = testing::tempDir("cli_calibrate");
  // A unit whose std grows with distance (as the thesis's did): a0 0.9, a1 0.3, a2 0.5, and an
  // angle term 0.2, sampled exactly.
  auto sigma = [](double z, double theta) {
    return 0.9 + 0.3 * z + 0.5 * z * z + 0.2 * z * std::sqrt(z) * theta * theta / std::pow(M_PI / 2 - theta, 2);
  };
  {
    std::ofstream f(dir + "/angles.csv");
    f.precision(12);
    f << "distance_m,angle_deg,std_mm\n";
    for (double z : {0.6, 0.8, 1.0, 1.5})
      for (double deg : {0.0, 30.0, 60.0}) f << z << "," << deg << "," << sigma(z, deg * M_PI / 180) << "\n";
  }
  const Outcome fit = runCli("calibrate-noise " + dir + "/angles.csv --out " + dir + "/keys.yaml");
  ASSERT_EQ(fit.code, 0) << fit.output;
  for (const char* key : {"noise_a0_mm: 0.900000", "noise_a1_mm: 0.300000", "noise_a2_mm: 0.500000", "noise_a3_mm: 0.200000"})
    EXPECT_NE(fit.output.find(key), std::string::npos) << key << "\n" << fit.output;
  EXPECT_TRUE(std::filesystem::exists(dir + "/keys.yaml"));
  // The keys are a scenario fragment: they load.
  const Outcome load = runCli("scene " + dir + "/keys.yaml --export " + dir + "/w.ply");
  EXPECT_EQ(load.code, 0) << load.output;
  // Distances only: a0..a2 fitted, the angle term kept.
  {
    std::ofstream f(dir + "/plain.csv");
    f.precision(12);
    f << "distance_m,std_mm\n";
    for (double z : {0.6, 0.7, 0.8, 0.9, 1.0}) f << z << "," << sigma(z, 0.0) << "\n";
  }
  const Outcome plain = runCli("calibrate-noise " + dir + "/plain.csv");
  ASSERT_EQ(plain.code, 0) << plain.output;
  EXPECT_NE(plain.output.find("noise_a2_mm: 0.500000"), std::string::npos) << plain.output;
  EXPECT_NE(plain.output.find("noise_a3_mm: 0.100000"), std::string::npos) << plain.output;
  // Bad tables name the file and line.
  std::ofstream(dir + "/bad.csv") << "distance_m,std_mm\n0.6,1.2\n0.7,abc\n";
  const Outcome bad = runCli("calibrate-noise " + dir + "/bad.csv");
  EXPECT_EQ(bad.code, 2);
  EXPECT_NE(bad.output.find("bad.csv:3"), std::string::npos) << bad.output;
  std::ofstream(dir + "/few.csv") << "distance_m,std_mm\n0.6,1.2\n0.6,1.3\n0.6,1.25\n";
  EXPECT_EQ(runCli("calibrate-noise " + dir + "/few.csv").code, 2);
}

TEST(Cli, DepthSpeedExperimentGrowsWithSpeed) {
  const std::string dir = testing::tempDir("cli_speed");
  const Outcome ok = runCli("experiment depth-speed --out " + dir + "/out --speeds 0 0.1 1 2");
  ASSERT_EQ(ok.code, 0) << ok.output;
  std::ifstream csv(dir + "/out/depth_speed.csv");
  std::string line;
  std::getline(csv, line);
  EXPECT_EQ(line, "speed_mps,mean_abs_error_mm,rms_error_mm,valid_fraction");
  std::vector<double> error;
  while (std::getline(csv, line)) error.push_back(std::stod(line.substr(line.find(',') + 1)));
  ASSERT_EQ(error.size(), 4u);
  EXPECT_EQ(error[0], 0.0);
  EXPECT_GT(error[1], 0.0);
  EXPECT_NEAR(error[2] / error[1], 10.0, 1.0);  // linear in speed
  EXPECT_NEAR(error[3] / error[2], 2.0, 0.2);
  expectCleanFailure(runCli("experiment depth-speed --out " + dir + "/bad --speeds -1"), dir + "/bad", {"--speeds"});
}

TEST(Cli, TrajectoryErrorSplitsTheErrorWithTheOrientationsAligned) {
  // A straight 10 m track; the estimate bows 5 mm sideways (a parabola, level at both ends) and
  // is written in a frame rolled 0.3 rad about the track and moved. Positions alone leave that
  // roll free, so the split would be arbitrary; with the orientations aligned too the bow is
  // all lateral (y) and nothing vertical.
  const std::string dir = testing::tempDir("cli_trajectory_error");
  Eigen::Isometry3d G = Eigen::Isometry3d::Identity();
  G.translate(Eigen::Vector3d(1.0, -2.0, 0.5));
  G.rotate(Eigen::AngleAxisd(0.3, Eigen::Vector3d::UnitX()));
  std::ofstream est(dir + "/est.txt"), gt(dir + "/gt.txt");
  const int n = 201;
  double sq = 0, sum = 0;
  std::vector<double> bows;
  for (int i = 0; i < n; ++i) {
    const double u = 2.0 * i / (n - 1) - 1.0;
    bows.push_back(5e-3 * (1 - u * u));
    sum += bows.back();
  }
  for (double b : bows) sq += (b - sum / n) * (b - sum / n);
  const double bow_rms = std::sqrt(sq / n);  // the bow less its mean: what a fit leaves
  for (int i = 0; i < n; ++i) {
    const Eigen::Vector3d p(0.05 * i, 0.0, 0.0);
    const Eigen::Isometry3d E = G * Eigen::Translation3d(p + Eigen::Vector3d(0, bows[i], 0));
    const Eigen::Quaterniond q(E.rotation());
    char row[256];
    std::snprintf(row, sizeof row, "%.3f %.9f %.9f %.9f %.9f %.9f %.9f %.9f\n", 0.5 * i, E.translation().x(),
                  E.translation().y(), E.translation().z(), q.x(), q.y(), q.z(), q.w());
    est << row;
    std::snprintf(row, sizeof row, "%.3f %.9f 0 0 0 0 0 1\n", 0.5 * i, p.x());
    gt << row;
  }
  est.close();
  gt.close();
  const Outcome r = runShell("/usr/bin/python3 " + std::string(SCANBENCH_SOURCE_DIR) +
                             "/scripts/trajectory_error.py " + dir + "/est.txt " + dir + "/gt.txt");
  ASSERT_EQ(r.code, 0) << r.output;
  double ate = 0, x = 0, y = 0, z = 0;
  const auto at = r.output.find("ATE ");
  ASSERT_NE(at, std::string::npos) << r.output;
  ASSERT_EQ(std::sscanf(r.output.c_str() + at, "ATE %lf mm over %*f m; orientations aligned too: rms x %lf, y %lf, z %lf",
                        &ate, &x, &y, &z),
            4)
      << r.output;
  EXPECT_NEAR(y, bow_rms * 1e3, 0.02) << r.output;
  EXPECT_LT(z, 0.02) << r.output;
  EXPECT_LT(x, 0.02) << r.output;
  EXPECT_LE(ate, y + 0.01) << r.output;  // the positions' own alignment, no worse
}

}  // namespace
}  // namespace scanbench
