#include "bench/Commands.hpp"


#include <sys/resource.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <set>
#include <unordered_set>
#include <functional>
#include <map>
#include <iostream>
#include <memory>
#include <numeric>
#include <optional>
#include <stdexcept>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <tbb/parallel_for.h>

#include "bench/HtmlReport.hpp"
#include "bench/JsonFiles.hpp"
#include "bench/OutputDir.hpp"
#include "bench/RegistrationBias.hpp"
#include "bench/ReportFiles.hpp"
#include "bench/Scenario.hpp"
#include "core/AtomicFile.hpp"
#include "core/Error.hpp"
#include "core/ExtrinsicCalibration.hpp"
#include "core/HeightFieldMesh.hpp"
#include "core/Metrics.hpp"
#include "core/RoadDistress.hpp"
#include "core/RoadProfile.hpp"
#include "core/MeshIo.hpp"
#include "core/Rosbag.hpp"
#include "core/TumDataset.hpp"
#include "scenes/WorldTruth.hpp"
#include "scenes/TrackAlignment.hpp"
#include "scenes/WorldTiling.hpp"
#include "sim/KeyedRandom.hpp"
#include "sim/RayCaster.hpp"
#include "sim/WorldWindow.hpp"
#include "sim/TopView.hpp"

namespace fs = std::filesystem;
using nlohmann::json;

namespace scanbench {

namespace {

constexpr const char* kRunMarker = "report.json";
constexpr const char* kProcessMarker = "process.json";
constexpr const char* kDatasetMarker = "calibration.yaml";

/// Progress on stderr: a live counter on a terminal, a line every quarter otherwise.
class Progress {
 public:
  explicit Progress(std::string label) : label_(std::move(label)), tty_(isatty(2)) {}
  ~Progress() {
    if (tty_ && shown_) std::cerr << "\n";
  }
  void operator()(std::size_t done, std::size_t total) {
    if (tty_) {
      std::cerr << "\r" << label_ << " " << done << "/" << total << std::flush;
      shown_ = true;
    } else if (total > 0 && done * 4 / total > quarter_) {
      quarter_ = done * 4 / total;
      std::cerr << label_ << " " << done << "/" << total << "\n";
    }
  }

 private:
  std::string label_;
  bool tty_;
  bool shown_ = false;
  std::size_t quarter_ = 0;
};

void writeText(const std::string& path, const std::string& text) {
  AtomicOfstream f(path);
  f.stream() << text;
  f.commit();
}

/// Simulates the scenario's survey or inspection run into `dir`: the rail cart over the track
/// (the inspection run's with its defects), or the road trailer over the road (the same road
/// in both runs).
SimulationStats simulateOne(const Scenario& sc, bool survey, const std::string& dir, const std::string& label,
                            bool vehicle_only = false) {
  Progress progress("simulate " + label);
  const auto report = [&](int k, int n) { progress(k, std::max(k, n)); };
  SimulationOptions sim = survey ? sc.surveySimulation() : sc.inspectionSimulation();
  sim.vehicle_only = vehicle_only;
  try {
    if (sc.world_type == "road") return simulateRoadRun(sc.road, sim, dir, report);
    return simulateRailRun(survey ? sc.world : sc.inspectionWorld(), sim, dir, report);
  } catch (const std::invalid_argument& e) {
    throw InputError(sc.path + ": " + e.what());
  }
}

json roadProfilesJson(const RoadProfiles& rp) {
  json paths = json::array();
  for (const auto& w : rp.paths)
    paths.push_back({{"camera", w.camera}, {"lateral_m", w.lateral_m}, {"coverage", w.coverage},
                     {"iri_m_per_km", w.iri_m_per_km}, {"segment_iri_m_per_km", w.segment_iri_m_per_km}});
  const Eigen::Vector3d& first = rp.centre_map.front();
  const Eigen::Vector3d& last = rp.centre_map.back();
  return {{"plane", {{"a", rp.plane(0)}, {"b", rp.plane(1)}, {"c", rp.plane(2)}}},
          {"station0_m", rp.station0_m}, {"sample_m", rp.sample_m}, {"stations", rp.centre_map.size()},
          {"centre_first_map", {first.x(), first.y(), first.z()}},
          {"centre_last_map", {last.x(), last.y(), last.z()}},
          {"paths", paths}};
}

/// The measured profiles with the truth's header (x_m: the station, along the rig's path).
void writeRoadProfileCsv(const std::string& path, const RoadProfiles& rp) {
  AtomicOfstream f(path);
  f.stream() << "x_m";
  const char* names[] = {"z_left_m", "z_right_m"};
  for (std::size_t p = 0; p < rp.paths.size(); ++p)
    f.stream() << "," << (rp.paths.size() == 2 ? names[p] : ("z_" + rp.paths[p].camera + "_m").c_str());
  f.stream() << "\n";
  char b[48];
  for (std::size_t i = 0; i < rp.centre_map.size(); ++i) {
    std::snprintf(b, sizeof b, "%.4f", rp.station0_m + i * rp.sample_m);
    f.stream() << b;
    for (const auto& w : rp.paths) {
      std::snprintf(b, sizeof b, ",%.7f", w.z_m[i]);
      f.stream() << b;
    }
    f.stream() << "\n";
  }
  f.commit();
}

/// The run's map with its changed points in red and the points of material gone (from the
/// prior map) added in blue: CloudCompare and MeshLab show the changes over the track.
/// changes.ply, written as the batches are compared: each batch's map points, red where they
/// are material added (in anything the batch found), then the material gone (blue) of every
/// detection at the end.
class ChangesPlyWriter {
 public:
  explicit ChangesPlyWriter(const std::string& path) : ply_(path) {}
  void batch(const std::vector<MapPoint>& points, const std::vector<Detection>& found) {
    auto key = [](const Eigen::Vector3f& p) { return std::array<float, 3>{p.x(), p.y(), p.z()}; };
    std::set<std::array<float, 3>> added;  // the points exactly: they are the map's own
    for (const auto& d : found)
      if (d.height_m >= 0)
        for (const auto& m : d.members) added.insert(key(m));
    if (added.empty()) return ply_.append(points);
    std::vector<MapPoint> out;  // a block at a time: no second copy of a batch
    for (std::size_t a = 0; a < points.size(); a += std::size_t{1} << 16) {
      out.assign(points.begin() + std::ptrdiff_t(a),
                 points.begin() + std::ptrdiff_t(std::min(points.size(), a + (std::size_t{1} << 16))));
      for (MapPoint& p : out)
        if (added.count(key(p.position))) p.rgb = {255, 0, 0};
      ply_.append(out);
    }
  }
  void commit(const std::vector<Detection>& detections) {
    std::vector<MapPoint> gone;
    for (const auto& d : detections)
      if (d.height_m < 0)
        for (const auto& m : d.members) {
          MapPoint p;
          p.position = m;
          p.normal = Eigen::Vector3f::UnitZ();
          p.rgb = {0, 64, 255};
          p.observations = 1;
          gone.push_back(p);
        }
    ply_.append(gone);
    ply_.commit();
  }

 private:
  PlyMapWriter ply_;
};

struct ProcessOutput {
  RunResult result;
  std::size_t frames = 0;
  Trajectory truth;  ///< the recording's ground truth of camera 0, if it has one
};

/// The rig's true extrinsics, where a recording has the truth of the cart and of each camera
/// (`cart/groundtruth.txt`, camN/groundtruth.txt): the camera's true pose in the cart's at each
/// of its frames, averaged (a rigid mount: one pose). nullopt for a camera without.
std::vector<std::optional<Eigen::Isometry3d>> trueExtrinsics(const std::string& dataset, const FrameSource& source) {
  const RigCalibration& calibration = source.calibration();
  std::vector<std::optional<Eigen::Isometry3d>> truth(calibration.cameras.size());
  const std::string cart_truth = dataset + "/cart/groundtruth.txt";
  if (!fs::is_regular_file(cart_truth)) return truth;
  const Trajectory cart = readTumTrajectory(cart_truth);
  for (std::size_t c = 0; c < truth.size() && !cart.empty(); ++c) {
    Eigen::Vector3d w = Eigen::Vector3d::Zero(), t = Eigen::Vector3d::Zero();
    std::optional<Eigen::Matrix3d> R0;
    int n = 0;
    for (const TimedPose& p : source.groundTruth(int(c))) {
      const double tc = p.t - calibration.cameras[c].clock_offset_s;
      if (tc < cart.front().t || tc > cart.back().t) continue;
      const Eigen::Isometry3d X = interpolatePose(cart, tc).inverse() * p.T;
      if (!R0) R0 = X.linear();
      const Eigen::AngleAxisd aa(X.linear() * R0->transpose());
      w += aa.axis() * aa.angle();
      t += X.translation();
      ++n;
    }
    if (n == 0) continue;
    w /= n;
    Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
    X.linear() = (w.norm() > 0 ? Eigen::AngleAxisd(w.norm(), w.normalized()).toRotationMatrix()
                               : Eigen::Matrix3d::Identity()) * *R0;
    X.translation() = t / n;
    truth[c] = X;
  }
  return truth;
}

/// Writes `dir`/`calibration_file` (`nominal` with the refined extrinsics) and
/// `dir`/extrinsics.json, and returns the latter's content: per camera the nominal and refined
/// extrinsic, the correction and its std per axis (roll, pitch, yaw about the cart's axes in
/// degrees, then x, y, z in mm), which axes the run observes, and against `truth`, where
/// known, the error before and after.
json writeExtrinsics(const std::string& dir, const std::string& calibration_file, const std::string& dataset,
                     const RigCalibration& nominal, const ExtrinsicCalibrationResult& r,
                     const ExtrinsicCalibrationOptions& options,
                     const std::vector<std::optional<Eigen::Isometry3d>>& truth) {
  RigCalibration refined = nominal;
  for (std::size_t c = 0; c < refined.cameras.size(); ++c)
    refined.cameras[c].T_cart_cam = r.refinement.cameras.at(c).T_cart_cam;
  writeCalibration(dir + "/" + calibration_file, refined);
  using Vec6 = Eigen::Matrix<double, 6, 1>;
  // The pose's error against the truth, the rotation on the cart side.
  const auto errorOf = [](const Eigen::Isometry3d& X, const Eigen::Isometry3d& X_true) {
    const Eigen::AngleAxisd aa(X.linear() * X_true.linear().transpose());
    Vec6 e;
    e.head<3>() = aa.axis() * aa.angle() * 180 / M_PI;
    e.tail<3>() = (X.translation() - X_true.translation()) * 1e3;
    return e;
  };
  const auto scaled = [](const Vec6& v) {  // (rad, m) to (deg, mm)
    Vec6 s;
    s.head<3>() = v.head<3>() * 180 / M_PI;
    s.tail<3>() = v.tail<3>() * 1e3;
    return s;
  };
  const auto arr = [](const Vec6& v) {
    json a = json::array();
    for (int k = 0; k < 6; ++k) a.push_back(std::isfinite(v[k]) ? json(v[k]) : json(nullptr));
    return a;
  };
  const auto poseJson = [](const Eigen::Isometry3d& X) {
    const Eigen::Quaterniond q(X.linear());
    return json{{"t_m", {X.translation().x(), X.translation().y(), X.translation().z()}},
                {"q_xyzw", {q.x(), q.y(), q.z(), q.w()}}};
  };
  const ExtrinsicRefinementOptions& ro = options.refine;
  json cams = json::array();
  for (std::size_t c = 0; c < refined.cameras.size(); ++c) {
    const ExtrinsicEstimate& e = r.refinement.cameras[c];
    const Vec6 sd = scaled(e.sigma);
    std::vector<double> observed(e.observed.data(), e.observed.data() + 6);
    for (double& f : observed) f = std::round(f * 1000) / 1000;
    json cj = {{"camera", nominal.cameras[c].name},
               {"motions", e.motions},
               {"nominal", poseJson(nominal.cameras[c].T_cart_cam)},
               {"refined", poseJson(e.T_cart_cam)},
               {"correction", arr(scaled(e.correction))},
               {"std", arr(sd)},
               {"observed", observed}};
    if (c < truth.size() && truth[c]) {
      cj["truth"] = poseJson(*truth[c]);
      cj["error_before"] = arr(errorOf(nominal.cameras[c].T_cart_cam, *truth[c]));
      cj["error_after"] = arr(errorOf(e.T_cart_cam, *truth[c]));
    }
    cams.push_back(cj);
  }
  const json report = {
      {"dataset", dataset},
      {"calibration", calibration_file},
      {"gap", options.gap},
      {"step", options.step},
      {"prior", {{"rotation_deg", ro.prior_rotation_deg}, {"translation_mm", ro.prior_translation_mm}}},
      {"heading_sigma_mm_per_m", ro.heading_sigma_mm_per_m},
      {"heading_vertical_sigma_mm_per_m", ro.heading_vertical_sigma_mm_per_m},
      {"min_information_gain", ro.min_information_gain},
      {"pairs", r.pairs},
      {"pairs_skipped", r.pairs_skipped},
      {"pairs_failed", r.pairs_failed},
      {"camera_motions", r.camera_motions},
      {"camera_motions_failed", r.camera_motions_failed},
      {"ground_planes", r.ground_planes},
      {"passes", r.passes},
      {"settled", r.settled},
      {"timing", {{"wall_ms", r.wall_ms}}},  // the one field that differs between runs
      {"observed_directions", r.refinement.observed_directions},
      {"iterations", r.refinement.iterations},
      {"converged", r.refinement.converged},
      {"initial_cost", r.refinement.initial_cost},
      {"final_cost", r.refinement.final_cost},
      {"axes", {"roll_deg", "pitch_deg", "yaw_deg", "x_mm", "y_mm", "z_mm"}},
      {"frame", "rotation about the cart's x, y, z (R = Exp(correction) R_nominal), then position along them; "
                "the std is the run's before the unobserved directions are held at the nominal; observed: the "
                "fraction of each axis outside the held directions (0.5: against the other camera only)"},
      {"cameras", cams}};
  writeJson(dir + "/extrinsics.json", report);
  return report;
}

/// An axis's observed fraction in the table.
const char* observedWord(double fraction) {
  return fraction > 0.9 ? "yes" : fraction > 0.1 ? "partly" : "no";
}

/// extrinsics.json's table on stdout.
void printExtrinsics(const json& report) {
  const char* axes[6] = {"roll", "pitch", "yaw", "x", "y", "z"};
  const bool truth = !report["cameras"].empty() && report["cameras"][0].contains("error_after");
  std::printf("%-6s %-5s %12s %10s %9s %8s", "camera", "axis", "correction", "std", "observed", "motions");
  if (truth) std::printf(" %14s %14s", "error before", "error after");
  std::printf("   (deg / mm, cart axes)\n");
  const auto num = [](const json& v) { return v.is_number() ? v.get<double>() : std::nan(""); };
  for (const auto& cj : report["cameras"])
    for (int k = 0; k < 6; ++k) {
      std::printf("%-6s %-5s %12.4f %10.4f %9s %8d", cj["camera"].get<std::string>().c_str(), axes[k],
                  num(cj["correction"][k]), num(cj["std"][k]), observedWord(cj["observed"][k].get<double>()),
                  cj["motions"].get<int>());
      if (truth && cj.contains("error_after"))
        std::printf(" %14.4f %14.4f", num(cj["error_before"][k]), num(cj["error_after"][k]));
      std::printf("\n");
    }
  std::printf("%d pairs (%d failed), %d camera motions (%d failed), %d of %zu directions observed, %s\n",
              report["pairs"].get<int>(), report["pairs_failed"].get<int>(), report["camera_motions"].get<int>(),
              report["camera_motions_failed"].get<int>(), report["observed_directions"].get<int>(),
              6 * report["cameras"].size(), report["converged"].get<bool>() ? "converged" : "not converged");
}

/// Runs the core on a dataset and writes camN/trajectory.txt, process.json, with the pose graph
/// pose_graph.g2o (the graph as given to the solver) and, with a prior,
/// detections.json and changes.ply into `out`, and the run's map to `map_path`. With `road`: the
/// wheel-path profiles into `out`/road_profile.csv and their IRI into process.json.
/// `stream_map`, or a run compared with its prior: the map is written as its tiles are finished
/// (or its batches compared), and the output's RunResult::map is empty.
ProcessOutput processDataset(const std::string& dataset, const PipelineOptions& options,
                             const PriorMap* prior, const std::string& out,
                             const std::string& map_path, const std::string& label,
                             const RoadProfileOptions* road = nullptr, const SourceOptions& source = {},
                             bool stream_map = false) {
  const bool compared = prior && options.detect_changes && !road;
  PipelineOptions po = options;
  if (road) {
    po.road_profile = true;
    po.road = *road;
  }
  std::optional<PlyMapWriter> map_writer;
  std::optional<ChangesPlyWriter> changes_writer;
  if (stream_map || compared) map_writer.emplace(map_path);
  if (compared) changes_writer.emplace(out + "/changes.ply");
  const std::unique_ptr<FrameSource> opened = openFrameSource(dataset, source);
  const FrameSource& reader = *opened;
  ProcessOutput o;
  o.frames = reader.size();
  o.truth = reader.groundTruth(0);
  {
    Progress progress("process " + label);
    try {
      MapSink sink;
      ChangeSink changes;
      if (map_writer) sink = [&](const std::vector<MapPoint>& points) { map_writer->append(points); };
      if (changes_writer)
        changes = [&](const std::vector<MapPoint>& points, const std::vector<Detection>& found) {
          changes_writer->batch(points, found);
        };
      // The pose graph as given to the solver, for other solvers and scripts to read.
      const PoseGraphSink graph = [&](const PoseGraph& g) {
        fs::create_directories(out);
        AtomicOfstream file(out + "/pose_graph.g2o");
        g.writeG2o(file.stream());
        file.commit();
      };
      o.result = processRun(reader, po, prior, [&](std::size_t k, std::size_t n) { progress(k, n); }, sink, changes,
                            graph);
    } catch (const InputError& e) {
      throw InputError(dataset + ": " + e.what());
    }
  }
  const RunResult& r = o.result;
  const auto& calib = reader.calibration();
  for (std::size_t c = 0; c < calib.cameras.size(); ++c) {
    fs::create_directories(out + "/" + calib.cameras[c].name);
    writeTumTrajectory(out + "/" + calib.cameras[c].name + "/trajectory.txt", r.cameras[c],
                       "estimated camera pose in the map frame (" + std::string(prior ? "prior map" : "first cart pose") + ")");
  }
  if (map_writer) map_writer->commit();
  else writePly(map_path, r.map);
  json roughness;
  if (road) {
    const RoadProfiles& rp = *r.profiles;
    roughness = roadProfilesJson(rp);
    roughness["max_track_offset_m"] = rp.max_track_offset_m;
    roughness["profile_points"] = r.profile_points;
    writeRoadProfileCsv(out + "/road_profile.csv", rp);
    const RoadDistressStats& ds = r.distress;
    roughness["distress"] = {{"cells", ds.cells}, {"sunk_cells", ds.sunk_cells}, {"raised_cells", ds.raised_cells},
                             {"residual_rms_mm", ds.residual_rms_m * 1e3}, {"batches", r.distress_batches},
                             {"truncated", r.distress_truncated}, {"deferred_cells", r.distress_deferred}};
  }
  json frames = json::array();
  for (const auto& f : r.frames) {
    json j = {{"index", f.index}, {"t", f.t}, {"ok", f.ok}, {"inlier_ratio", f.inlier_ratio},
              {"rmse_mm", f.rmse_m * 1e3}, {"min_information", f.min_information},
              {"registration_ms", f.registration_ms}};
    if (f.iterations > 0) j["iterations"] = f.iterations;
    if (f.map_open_directions > 0) j["map_open_directions"] = f.map_open_directions;
    if (f.photometric_correspondences > 0) {
      j["photometric_correspondences"] = f.photometric_correspondences;
      j["photometric_rmse_mm"] = f.photometric_rmse_m * 1e3;
    }
    if (!f.ok) {
      j["failure"] = f.failure;
      std::cerr << "warning: " << dataset << ": frame " << f.index << " (t=" << formatTimestamp(f.t)
                << "): registration failed: " << f.failure << "; pose taken from the motion prior\n";
    }
    frames.push_back(j);
  }
  if (prior || road) {
    json dets = json::array();
    for (const auto& d : r.detections) {
      json j = {{"type", d.type}, {"x", d.position.x()}, {"y", d.position.y()},
                {"z", d.position.z()}, {"height_mm", d.height_m * 1e3},
                {"extent_m", {d.extent.x(), d.extent.y(), d.extent.z()}}, {"points", d.points}};
      if (!d.kind.empty()) j["kind"] = d.kind;
      if (d.area_m2 > 0) j["area_m2"] = d.area_m2;
      dets.push_back(j);
    }
    const ChangeDetectorStats& cs = r.change_stats;
    const LodChangeStats& ms = r.lod_stats;
    json stats;
    if (road) stats = roughness["distress"];
    else if (options.change_method == "ours")
      stats = {{"method", "ours"}, {"compared_new", ms.compared_new}, {"compared_map", ms.compared_map},
               {"noise_mm", ms.noise_m * 1e3}, {"distance_spread_mm", ms.distance_spread_m * 1e3},
               {"median_lod_mm", ms.median_lod_m * 1e3}, {"raised_points", ms.raised_points},
               {"missing_points", ms.missing_points}, {"unbacked", ms.unbacked}, {"seen_once", ms.seen_once}, {"unviewed", ms.unviewed},
               {"noise_tails", ms.noise_tails},
               {"batches", r.change_batches}, {"peak_batch_points", r.change_peak_points},
               {"truncated", r.change_truncated}, {"deferred_cells", r.change_deferred}};
    else
      stats = {{"method", "thesis"}, {"median_observations", cs.median_observations},
               {"min_observations_used", cs.min_observations_used}, {"new_voxel_points", cs.new_voxel_points},
               {"changed_points", cs.changed_points}, {"batches", r.change_batches},
               {"peak_batch_points", r.change_peak_points}, {"truncated", r.change_truncated},
               {"deferred_cells", r.change_deferred}};
    writeJson(out + "/detections.json", {{"frame", "map"}, {"detections", dets}, {"stats", stats}});
    if (changes_writer) changes_writer->commit(r.detections);
  }
  json process = {{"dataset", dataset},
             {"frames", frames},
             {"failed_frames", r.failed_frames},
             {"map_partial_frames", r.map_partial_frames},
             {"map_points", r.map_points},
             {"map_reopened_voxels", r.map_reopened_voxels},
             {"prior_loads", r.prior_loads},
             {"registration", {{"method", registrationMethodName(options.method)},
                               {"mapping", options.pose_graph ? "posegraph" : "chain"},
                               {"bias_corrected_gaps", options.registration_bias.size()},
                               {"skip_edges", r.skip_edges},
                               {"used_odometry", r.used_odometry},
                               {"used_imu", r.used_imu},
                               {"gyro_bias_rad_s", {r.gyro_bias.x(), r.gyro_bias.y(), r.gyro_bias.z()}},
                               {"odometry_edges", r.odometry_edges},
                               {"gravity_edges", r.gravity_edges},
                               {"gyro_edges", r.gyro_edges},
                               {"skip_edges_failed", r.skip_edges_failed},
                               {"graph", {{"relative_edges", r.graph.relative_edges},
                                          {"absolute_edges", r.graph.absolute_edges},
                                          {"initial_cost", r.graph.initial_cost},
                                          {"final_cost", r.graph.final_cost},
                                          {"iterations", r.graph.iterations},
                                          {"converged", r.graph.converged},
                                          {"accel_tilt_rad", {r.graph.accel_tilt.x(), r.graph.accel_tilt.y(),
                                                              r.graph.accel_tilt.z()}},
                                          {"up_in_map", {r.graph.up_in_map.x(), r.graph.up_in_map.y(),
                                                         r.graph.up_in_map.z()}},
                                          {"gyro_bias_first_rad_s", {r.graph.gyro_bias_first.x(), r.graph.gyro_bias_first.y(),
                                                                     r.graph.gyro_bias_first.z()}},
                                          {"gyro_bias_last_rad_s", {r.graph.gyro_bias_last.x(), r.graph.gyro_bias_last.y(),
                                                                    r.graph.gyro_bias_last.z()}},
                                          {"solve_ms", r.graph.solve_ms}}}}},
             {"timing", {{"registration_ms_per_frame", r.registration_ms_per_frame},
                         {"registration_ms_median", r.registration_ms_median}}}};
  if (road) process["roughness"] = roughness;
  if (r.extrinsics) {
    // The run was processed with these (not calibration.yaml: a run's directory is no dataset).
    const json ext = writeExtrinsics(out, "refined_calibration.yaml", dataset, calib, *r.extrinsics, po.extrinsics,
                                     trueExtrinsics(dataset, reader));
    // Registration timing above is the processing pass's; the refinement's pre-pass apart.
    process["timing"]["extrinsics_ms"] = r.extrinsics->wall_ms;
    process["extrinsics"] = {{"refined", true},
                             {"report", "extrinsics.json"},
                             {"calibration", "refined_calibration.yaml"},
                             {"observed_directions", ext["observed_directions"]}};
  }
  writeJson(out + "/" + kProcessMarker, process);
  return o;
}

/// `frames`: the rig frames registered (with cameras at their own rates more than camera 0's
/// poses, which the metrics are of).
json trajectoryJson(const TrajectoryMetrics& m, int failed_frames, int frames) {
  return {{"ate_rmse_m", m.ate_rmse_m},         {"ate_max_m", m.ate_max_m},
          {"rpe_trans_rmse_m", m.rpe_trans_rmse_m}, {"rpe_rot_rmse_deg", m.rpe_rot_rmse_rad * 180 / M_PI},
          {"drift_percent", m.drift_percent},   {"path_length_m", m.path_length_m},
          {"along_track_rmse_m", m.along_track_rmse_m}, {"along_track_mean_m", m.along_track_mean_m},
          {"cross_track_rmse_m", m.cross_track_rmse_m},
          {"along_track_drift_percent", m.along_track_drift_percent},
          {"rpe_1m_trans_rmse_m", m.rpe_1m_trans_rmse_m},
          {"rpe_1m_rot_rmse_deg", m.rpe_1m_rot_rmse_rad * 180 / M_PI},
          {"poses", m.poses},                   {"failed_frames", failed_frames},
          {"frames", frames}};
}

/// A profile table's path (rows x_m, z_left_m, z_right_m, evenly spaced) at x, linearly;
/// clamped to its ends.
double profileAt(const std::vector<std::vector<double>>& rows, double x, int path) {
  const double dx = rows[1][0] - rows[0][0];
  const double u = std::clamp((x - rows[0][0]) / dx, 0.0, double(rows.size() - 1));
  const std::size_t i = std::min(std::size_t(u), rows.size() - 2);
  const double f = u - double(i);
  return (1 - f) * rows[i][1 + path] + f * rows[i + 1][1 + path];
}

/// A profile less its own least-squares line (its datum and grade are arbitrary).
Eigen::VectorXd lessItsLine(const std::vector<double>& x, const std::vector<double>& z) {
  const std::size_t n = z.size();
  Eigen::MatrixXd A(n, 2);
  Eigen::VectorXd b(n);
  for (std::size_t i = 0; i < n; ++i) A(i, 0) = 1, A(i, 1) = x[i], b(i) = z[i];
  const Eigen::Vector2d k = A.colPivHouseholderQr().solve(b);
  return b - A * k;
}

/// Road roughness against the truth: the measured profiles' stations placed in the world by the
/// trajectory alignment (the road runs along the world's x), the true profiles interpolated at
/// them, the IRI of both over the same stretch, and per true 10 m segment inside it.
json scoreRoughness(const json& measured, const std::string& profile_csv, const std::string& truth_dir,
                    const Eigen::Isometry3d& T_world_map) {
  const json world = readJson(truth_dir + "/world.json");
  const auto [truth_header, truth_rows] = readNumericCsv(truth_dir + "/road_profile.csv");
  const auto [header, rows] = readNumericCsv(profile_csv);
  if (truth_rows.size() < 2 || truth_header.size() != 3) throw InputError(truth_dir + "/road_profile.csv: expected x_m,z_left_m,z_right_m");
  if (rows.size() < 2 || header.size() != 3) throw InputError(profile_csv + ": expected x_m,z_left_m,z_right_m");
  auto vec = [](const json& j) { return Eigen::Vector3d(j[0].get<double>(), j[1].get<double>(), j[2].get<double>()); };
  const double x_first = (T_world_map * vec(measured.at("centre_first_map"))).x();
  const double x_last = (T_world_map * vec(measured.at("centre_last_map"))).x();
  const std::size_t n = rows.size();
  const double dx = measured.at("sample_m").get<double>();
  const double truth_dx = truth_rows[1][0] - truth_rows[0][0];
  if (!(truth_dx > 0)) throw InputError(truth_dir + "/road_profile.csv: x_m must increase");
  auto x_of = [&](std::size_t i) { return x_first + (x_last - x_first) * double(i) / double(n - 1); };
  const char* side[] = {"left", "right"};
  json out = {{"x_first_m", x_first}, {"x_last_m", x_last}};
  for (int p = 0; p < 2; ++p) {
    std::vector<double> z(n), t(n), along(n);
    for (std::size_t i = 0; i < n; ++i)
      z[i] = rows[i][1 + p], t[i] = profileAt(truth_rows, x_of(i), p), along[i] = double(i) * dx;
    const double iri = internationalRoughnessIndex(z, dx), iri_truth = internationalRoughnessIndex(t, dx);
    // Profile error after removing each one's own line.
    const double rms = std::sqrt((lessItsLine(along, z) - lessItsLine(along, t)).squaredNorm() / double(n));
    const std::string s = side[p];
    out["iri_" + s + "_m_per_km"] = iri;
    out["truth_iri_" + s + "_m_per_km"] = iri_truth;
    out["iri_" + s + "_error_percent"] = iri_truth > 0 ? 100.0 * (iri / iri_truth - 1.0) : 0.0;
    out["truth_road_iri_" + s + "_m_per_km"] = world.at("iri_m_per_km").at(s);
    out["profile_" + s + "_rms_error_mm"] = rms * 1e3;
    out["coverage_" + s] = measured.at("paths").at(p).at("coverage");
  }
  // The truth's own segments that lie inside the measured stretch.
  const double segment = world.at("segment_iri_m_per_km").at("segment_m").get<double>();
  const auto& truth_left = world["segment_iri_m_per_km"]["left"];
  const auto& truth_right = world["segment_iri_m_per_km"]["right"];
  const long per = std::lround(segment / dx);
  json segments = json::array();
  for (std::size_t k = 0; k < truth_left.size(); ++k) {
    const double x0 = double(k) * segment;
    const long i0 = long(std::ceil((x0 - x_first) / ((x_last - x_first) / double(n - 1)) - 1e-9));
    if (i0 < 0 || i0 + per >= long(n)) continue;
    json row = {{"x0_m", x0}, {"truth_left_m_per_km", truth_left[k]}, {"truth_right_m_per_km", truth_right[k]}};
    for (int p = 0; p < 2; ++p) {
      std::vector<double> z(per + 1);
      for (long i = 0; i <= per; ++i) z[i] = rows[i0 + i][1 + p];
      row[std::string(side[p]) + "_m_per_km"] = internationalRoughnessIndex(z, dx);
    }
    segments.push_back(row);
  }
  out["segments"] = segments;
  return out;
}

/// Each map point's signed distance (outside positive) to the true world surface: the point,
/// taken to the world by the trajectory alignment, ray-cast along its normal (from 2 cm outside
/// to 2 cm inside) into the world's tiles about it; NaN where nothing is hit.
struct SurfaceDeviations {
  std::vector<Eigen::Vector3f> p_world;
  std::vector<double> d;
};

/// Scores map points against the true world surface a world tile at a time (the tile and its
/// neighbours built; tiles asked for in increasing order build each once).
class SurfaceScorer {
 public:
  SurfaceScorer(const Scenario& sc, const Eigen::Isometry3d& T_world_map, bool survey)
      : sc_(sc),
        T_world_map_(T_world_map),
        road_(sc.world_type == "road"),
        rail_(survey ? sc.world : sc.inspectionWorld()),
        alignment_(rail_.alignment, rail_.length_m),
        tiling_(road_ ? sc.road.length_m : rail_.length_m, WorldWindowOptions{}.tile_m,
                road_ ? 0.0 : kRailWorldMargin_m) {}
  int tiles() const { return tiling_.count(); }
  int tileOf(const MapPoint& m) const {
    const Eigen::Vector3d p = T_world_map_ * m.position.cast<double>();
    return tiling_.tileOf(road_ ? p.x() : alignment_.station(p));
  }
  /// The points of tile `k`: each one's world position, and its deviation along its normal
  /// (NaN where nothing is hit).
  SurfaceDeviations deviations(const std::vector<const MapPoint*>& points, int k) {
    for (auto it = worlds_.begin(); it != worlds_.end();) it = it->first < k - 1 ? worlds_.erase(it) : std::next(it);
    for (int j = std::max(0, k - 1); j <= std::min(tiling_.count() - 1, k + 1); ++j)
      if (!worlds_.count(j)) {
        const auto [x0, x1] = tiling_.bounds(j);
        worlds_[j] = std::make_unique<World>(road_ ? buildRoadWorldTile(sc_.road, x0, x1, false)
                                                   : buildRailWorldTile(rail_, x0, x1));
      }
    std::vector<const TriangleMesh*> meshes;
    for (const auto& [j, w] : worlds_) meshes.push_back(&w->mesh);
    const RayCaster caster(meshes);
    SurfaceDeviations out;
    out.p_world.resize(points.size());
    out.d.assign(points.size(), std::nan(""));
    tbb::parallel_for(std::size_t(0), points.size(), [&](std::size_t i) {
      const MapPoint& m = *points[i];
      out.p_world[i] = (T_world_map_ * m.position.cast<double>()).cast<float>();
      const Eigen::Vector3f n = (T_world_map_.linear() * m.normal.cast<double>()).normalized().cast<float>();
      const float range = caster.castRay(out.p_world[i] + 0.02f * n, -n, 0.04f);
      if (range > 0) out.d[i] = 0.02 - range;
    });
    return out;
  }

 private:
  const Scenario& sc_;
  Eigen::Isometry3d T_world_map_;
  bool road_;
  RailWorldOptions rail_;
  TrackAlignment alignment_;
  WorldTiling tiling_;
  std::map<int, std::unique_ptr<World>> worlds_;
};

/// Each map point taken to the world by the trajectory alignment and ray-cast along its normal
/// (from 2 cm outside to 2 cm inside) into the world's tiles about it; NaN where nothing is hit.
SurfaceDeviations surfaceDeviations(const std::vector<MapPoint>& map, const Eigen::Isometry3d& T_world_map,
                                    const Scenario& sc, bool survey) {
  SurfaceScorer scorer(sc, T_world_map, survey);
  std::vector<std::vector<std::size_t>> in_tile(scorer.tiles());
  for (std::size_t i = 0; i < map.size(); ++i) in_tile[scorer.tileOf(map[i])].push_back(i);
  SurfaceDeviations out;
  out.p_world.resize(map.size());
  out.d.assign(map.size(), std::nan(""));
  std::vector<const MapPoint*> points;
  for (int k = 0; k < scorer.tiles(); ++k) {
    if (in_tile[k].empty()) continue;
    points.clear();
    for (std::size_t i : in_tile[k]) points.push_back(&map[i]);
    const SurfaceDeviations dev = scorer.deviations(points, k);
    for (std::size_t m = 0; m < points.size(); ++m) out.p_world[in_tile[k][m]] = dev.p_world[m], out.d[in_tile[k][m]] = dev.d[m];
  }
  return out;
}

/// rms, mean, median and p95 of the deviations hit (|d| kept as floats: 4 bytes a point).
class AccuracyStats {
 public:
  void add(double d) {
    if (std::isnan(d)) return;
    sq_ += d * d, sum_ += d;
    abs_.push_back(float(std::abs(d)));
  }
  json toJson(std::size_t points) {
    json out = {{"points", points}, {"within_20mm", abs_.size()}};
    if (abs_.empty()) return out;
    std::sort(abs_.begin(), abs_.end());
    out["rms_mm"] = std::sqrt(sq_ / double(abs_.size())) * 1e3;
    out["mean_mm"] = sum_ / double(abs_.size()) * 1e3;
    out["median_abs_mm"] = double(abs_[abs_.size() / 2]) * 1e3;
    out["p95_abs_mm"] = double(abs_[abs_.size() * 95 / 100]) * 1e3;
    return out;
  }

 private:
  double sq_ = 0, sum_ = 0;
  std::vector<float> abs_;
};

/// The map against the true world surface: rms, mean, median and p95 of the deviations.
json mapAccuracy(const std::vector<MapPoint>& map, const Eigen::Isometry3d& T_world_map, const Scenario& sc,
                 bool survey) {
  AccuracyStats stats;
  for (double v : surfaceDeviations(map, T_world_map, sc, survey).d) stats.add(v);
  return stats.toJson(map.size());
}

/// The same of a map read from its PLY: its blocks' world tiles found in one pass, then each
/// tile's points read from the blocks that hold some.
json mapAccuracy(const PriorMap& map, const Eigen::Isometry3d& T_world_map, const Scenario& sc, bool survey) {
  SurfaceScorer scorer(sc, T_world_map, survey);
  std::vector<std::pair<int, int>> span(map.blocks());  // each block's first and last tile
  std::vector<MapPoint> block;
  for (std::size_t b = 0; b < map.blocks(); ++b) {
    map.readBlock(b, &block);
    span[b] = {scorer.tiles(), -1};
    for (const MapPoint& m : block) {
      const int k = scorer.tileOf(m);
      span[b] = {std::min(span[b].first, k), std::max(span[b].second, k)};
    }
  }
  AccuracyStats stats;
  std::vector<MapPoint> in_tile;
  std::vector<const MapPoint*> points;
  for (int k = 0; k < scorer.tiles(); ++k) {
    in_tile.clear();
    for (std::size_t b = 0; b < map.blocks(); ++b) {
      if (k < span[b].first || k > span[b].second) continue;
      map.readBlock(b, &block);
      for (const MapPoint& m : block)
        if (scorer.tileOf(m) == k) in_tile.push_back(m);
    }
    if (in_tile.empty()) continue;
    points.clear();
    for (const MapPoint& m : in_tile) points.push_back(&m);
    for (double v : scorer.deviations(points, k).d) stats.add(v);
  }
  return stats.toJson(map.size());
}

/// The thesis's height-field meshes of the prior map: 50 cm over all of it, 1 cm over its first
/// 10 m, and over 1 m in its middle the finest the map holds (1 mm with mapping.voxel_mm 1).
json writeMapMeshes(const PriorMap& map, double voxel_m, const std::string& dir) {
  if (map.size() == 0) return json::array();
  const double x_lo = map.bounds().min().x(), x_hi = map.bounds().max().x();
  const double fine = std::max(0.001, voxel_m), mid = 0.5 * (x_lo + x_hi);
  struct Spec {
    double cell, x0, x1;
  };
  std::vector<Spec> specs = {{0.5, -1e300, 1e300}, {0.01, x_lo, x_lo + 10.0}};
  if (fine < 0.01 - 1e-9) specs.push_back({fine, mid - 0.5, mid + 0.5});  // else the 1 cm mesh is the finest
  json out = json::array();
  const auto palette = heightFieldPalette();
  for (const Spec& sp : specs) {
    HeightFieldOptions o;
    o.cell_m = sp.cell, o.x0_m = sp.x0, o.x1_m = sp.x1;
    const TriangleMesh mesh = heightFieldMesh(map, o);
    char name[64];
    std::snprintf(name, sizeof name, "mesh_%gmm.ply", sp.cell * 1e3);
    writeMeshPly(dir + "/" + name, mesh, palette);
    out.push_back({{"file", name}, {"cell_m", sp.cell}, {"x0_m", std::max(x_lo, sp.x0)},
                   {"x1_m", std::min(x_hi, sp.x1)}, {"vertices", mesh.vertices.size()},
                   {"triangles", mesh.triangles.size()}});
  }
  return out;
}

/// Scores the process output in `dir` against the truth of `truth_dataset`.
json scoreDirectory(const std::string& dir, const std::string& truth_dataset, double tolerance_m) {
  const json process = readJson(dir + "/" + kProcessMarker);
  const RigCalibration calib = readCalibration(truth_dataset + "/calibration.yaml");
  const std::string cam0 = calib.cameras.at(0).name;
  const Trajectory estimate = readTumTrajectory(dir + "/" + cam0 + "/trajectory.txt");
  const std::string truth_path = truth_dataset + "/" + cam0 + "/groundtruth.txt";
  if (!fs::exists(truth_path)) throw InputError(truth_path + ": no ground truth in this dataset");
  const Trajectory truth = readTumTrajectory(truth_path);
  TrajectoryMetrics m;
  try {
    m = evaluateTrajectory(estimate, truth);
  } catch (const InputError& e) {
    throw InputError(dir + ": " + e.what());
  }
  json report;
  const int rig_frames = process.contains("frames") ? int(process["frames"].size()) : m.poses;
  report["trajectory"] = trajectoryJson(m, process.value("failed_frames", 0), rig_frames);
  report["trajectory"]["camera"] = cam0;
  {
    // The map frame in the world (the alignment detections are taken to the world with).
    json rows = json::array();
    for (int r = 0; r < 4; ++r)
      rows.push_back({m.T_truth_estimate_full(r, 0), m.T_truth_estimate_full(r, 1),
                      m.T_truth_estimate_full(r, 2), m.T_truth_estimate_full(r, 3)});
    report["trajectory"]["T_world_map"] = rows;
  }

  // Defects: detections are in the map frame; the trajectory alignment takes them to the world.
  std::vector<DefectPoint> truth_defects, detected;
  json truth_list = json::array(), detected_list = json::array();
  const std::string defects_path = truth_dataset + "/truth/defects.json";
  const json truth_json = fs::exists(defects_path) ? readJson(defects_path) : json{{"defects", json::array()}};
  for (const auto& d : truth_json.at("defects")) {
    DefectPoint t{d.at("type").get<std::string>(),
                  Eigen::Vector3d(d.at("x").get<double>(), d.at("y").get<double>(), d.at("z").get<double>())};
    // Extended defects match over their footprint; heights signed (sunk negative).
    if (d.contains("diameter_m")) t.radius_m = d["diameter_m"].get<double>() / 2;
    else if (d.contains("length_m")) t.radius_m = d["length_m"].get<double>() / 2;
    if (d.contains("depth_mm")) t.height_mm = -d["depth_mm"].get<double>();
    else if (d.contains("height_mm")) t.height_mm = d["height_mm"].get<double>();
    else if (d.contains("largest_stone_mm")) t.height_mm = d["largest_stone_mm"].get<double>();
    truth_defects.push_back(t);
  }
  const std::string det_path = dir + "/detections.json";
  const json det_json = fs::exists(det_path) ? readJson(det_path) : json::object();
  json dets = fs::exists(det_path) ? det_json.at("detections") : json::array();
  // Ours: the share of the inspection map's voxels compared with the map (seen in enough frames
  // of each run, covered by the other).
  const json det_stats = det_json.value("stats", json::object());
  const double compared_fraction =
      det_stats.contains("compared_new") && process.value("map_points", 0) > 0
          ? det_stats["compared_new"].get<double>() / process["map_points"].get<double>()
          : NAN;
  for (auto& d : dets) {
    const Eigen::Vector3d p = m.T_truth_estimate_full * Eigen::Vector3d(d.at("x").get<double>(),
                                                                   d.at("y").get<double>(),
                                                                   d.at("z").get<double>());
    detected.push_back({d.at("type").get<std::string>(), p, 0.0, d.at("height_mm").get<double>()});
  }
  const DefectMatch match = matchDefects(detected, truth_defects, tolerance_m);
  int observable = 0, observable_found = 0;
  std::vector<int> truth_to_detection(truth_defects.size(), -1);
  for (std::size_t i = 0; i < detected.size(); ++i) {
    const int t = match.detection_to_truth[i];
    if (t >= 0) truth_to_detection[t] = static_cast<int>(i);
    json j = {{"type", detected[i].type}, {"x", detected[i].position.x()},
              {"y", detected[i].position.y()}, {"z", detected[i].position.z()},
              {"height_mm", dets[i].at("height_mm")}, {"truth_id", t >= 0 ? json(truth_json["defects"][t]["id"]) : json(nullptr)}};
    if (t >= 0) j["error_m"] = (detected[i].position - truth_defects[t].position).norm();
    if (match.fragment_of[i] >= 0) j["fragment_of"] = truth_json["defects"][match.fragment_of[i]]["id"];
    if (dets[i].contains("kind")) j["kind"] = dets[i]["kind"];
    detected_list.push_back(j);
  }
  for (std::size_t t = 0; t < truth_defects.size(); ++t) {
    json j = truth_json["defects"][t];
    j["detected"] = truth_to_detection[t] >= 0;
    if (j.value("observed_frames", 1) > 0) {
      ++observable;
      observable_found += truth_to_detection[t] >= 0;
    }
    truth_list.push_back(j);
  }
  json by_type = json::object();
  auto number = [](double v) { return std::isnan(v) ? json(nullptr) : json(v); };
  for (const TypeScore& ts : scoreDefectTypes(detected, truth_defects, match))
    by_type[ts.type] = {{"truth", ts.truth}, {"detected", ts.detected}, {"found", ts.found}, {"typed", ts.typed},
                        {"precision", ts.precision}, {"recall", ts.recall}, {"f1", ts.f1},
                        {"found_recall", ts.found_recall},
                        {"position_error_mean_m", number(ts.position_error_mean_m)},
                        {"height_error_mean_mm", number(ts.height_error_mean_mm)},
                        {"height_error_rms_mm", number(ts.height_error_rms_mm)}};
  report["defects"] = {{"precision", match.precision}, {"recall", match.recall}, {"f1", match.f1},
                       {"true_positives", match.true_positives},
                       {"false_positives", match.false_positives},
                       {"false_negatives", match.false_negatives},
                       {"fragments", match.fragments},
                       {"by_type", by_type},
                       {"match_tolerance_m", tolerance_m},
                       {"observable", observable},
                       {"recall_observable", observable > 0 ? double(observable_found) / observable : 1.0},
                       {"compared_fraction", std::isnan(compared_fraction) ? json(nullptr) : json(compared_fraction)},
                       {"truth", truth_list}, {"detected", detected_list}};
  if (process.contains("roughness")) {
    try {
      report["roughness"] = scoreRoughness(process["roughness"], dir + "/road_profile.csv", truth_dataset + "/truth",
                                           m.T_truth_estimate_full);
    } catch (const json::exception& e) {
      throw InputError(dir + ": roughness: a file lacks a key (" + std::string(e.what()) + ")");
    }
  }
  report["timing"] = process.value("timing", json::object());
  return report;
}

void printTable(const json& report) {
  auto row = [](const std::string& name, const std::string& value) {
    std::printf("  %-34s %s\n", name.c_str(), value.c_str());
  };
  auto num = [](double v, int digits) {
    char b[64];
    std::snprintf(b, sizeof b, "%.*f", digits, v);
    return std::string(b);
  };
  if (report.contains("scenario")) {
    const auto& s = report["scenario"];
    std::printf("scanbench run %s: seed %llu, %.1f m of %s, %.2f m/s, %.1f FPS, registration %s/%s, inspection %s\n",
                s.value("name", "").c_str(), static_cast<unsigned long long>(s.value("seed", 0ull)),
                s.value("length_m", 0.0), s.value("world", "rail").c_str(), s.value("speed_mps", 0.0), s.value("fps", 0.0),
                s.value("registration", "").c_str(), s.value("mapping", "").c_str(),
                s.value("inspection", "").c_str());
  }
  const auto& t = report["trajectory"];
  row("trajectory.ate_rmse_mm", num(t["ate_rmse_m"].get<double>() * 1e3, 3));
  row("trajectory.rpe_trans_rmse_mm", num(t["rpe_trans_rmse_m"].get<double>() * 1e3, 3));
  row("trajectory.rpe_rot_rmse_deg", num(t["rpe_rot_rmse_deg"].get<double>(), 4));
  row("trajectory.drift_percent", num(t["drift_percent"].get<double>(), 4));
  if (t.contains("along_track_drift_percent")) {
    row("trajectory.along_track_drift_percent", num(t["along_track_drift_percent"].get<double>(), 4));
    row("trajectory.cross_track_rmse_mm", num(t["cross_track_rmse_m"].get<double>() * 1e3, 3));
  }
  row("trajectory.failed_frames", std::to_string(t["failed_frames"].get<int>()) + " of " +
                                      std::to_string(t.value("frames", t["poses"].get<int>())));
  if (report.contains("survey")) {
    const auto& s = report["survey"]["trajectory"];
    row("survey.ate_rmse_mm", num(s["ate_rmse_m"].get<double>() * 1e3, 3));
    row("survey.drift_percent", num(s["drift_percent"].get<double>(), 4));
    if (s.contains("along_track_drift_percent"))
      row("survey.along_track_drift_percent", num(s["along_track_drift_percent"].get<double>(), 4));
  }
  const auto& d = report["defects"];
  row("defects.truth / detected", std::to_string(d["truth"].size()) + " / " + std::to_string(d["detected"].size()));
  row("defects.precision", num(d["precision"], 3));
  row("defects.recall", num(d["recall"], 3));
  row("defects.recall_observable", num(d["recall_observable"], 3) + " (" + std::to_string(d["observable"].get<int>()) +
                                       " seen by a camera)");
  row("defects.f1", num(d["f1"], 3));
  if (d.contains("by_type"))
    for (const auto& [type, ts] : d["by_type"].items())
      row("defects." + type, "P " + num(ts["precision"], 2) + " R " + num(ts["recall"], 2) + " F1 " + num(ts["f1"], 2) +
                                 " (" + std::to_string(ts["typed"].get<int>()) + " of " + std::to_string(ts["truth"].get<int>()) +
                                 " typed, " + std::to_string(ts["found"].get<int>()) + " found, " +
                                 std::to_string(ts["detected"].get<int>()) + " detected)");
  if (report.contains("roughness")) {
    const auto& r = report["roughness"];
    for (const char* s : {"left", "right"}) {
      const std::string k = s;
      row("roughness.iri_" + k + "_m_per_km",
          num(r["iri_" + k + "_m_per_km"], 3) + " (truth " + num(r["truth_iri_" + k + "_m_per_km"], 3) + ", " +
              (r["iri_" + k + "_error_percent"].get<double>() >= 0 ? "+" : "") + num(r["iri_" + k + "_error_percent"], 1) + " %)");
    }
    row("roughness.profile_rms_error_mm",
        num(r["profile_left_rms_error_mm"], 2) + " left, " + num(r["profile_right_rms_error_mm"], 2) + " right");
  }
  if (report.contains("map") && report["map"].contains("rms_mm"))
    row("map.accuracy_rms_mm", num(report["map"]["rms_mm"], 3) + " (median |d| " + num(report["map"]["median_abs_mm"], 3) +
                                   ", " + std::to_string(report["map"]["within_20mm"].get<std::size_t>()) + " of " +
                                   std::to_string(report["map"]["points"].get<std::size_t>()) + " points)");
  const auto& tm = report["timing"];
  if (tm.contains("sim_frames_per_s")) row("timing.sim_frames_per_s", num(tm["sim_frames_per_s"], 1));
  if (tm.contains("registration_ms_per_frame"))
    row("timing.registration_ms_per_frame", num(tm["registration_ms_per_frame"], 1));
}

}  // namespace

int commandSimulate(const SimulateArgs& args) {
  const Scenario sc = loadScenario(args.scenario, args.sets);
  if (args.run != "survey" && args.run != "inspection")
    throw InputError("--run '" + args.run + "': expected survey or inspection");
  StagedDirectory out(args.out, kDatasetMarker);
  if (args.format != "tum" && args.format != "rosbag")
    throw InputError("--format '" + args.format + "': expected tum or rosbag");
  if (args.format == "rosbag" && args.vehicle_only) throw InputError("--format rosbag: needs camera frames (not --vehicle-only)");
  if (args.format == "tum" && !args.depth_encoding.empty())
    throw InputError("--depth-encoding: only with --format rosbag (a dataset's depth is 16-bit PNG; its float depth "
                     "too: --set output.exr=true)");
  RosbagWriteOptions bag_options;
  bag_options.depth_encoding = args.depth_encoding.empty() ? "16UC1" : args.depth_encoding;
  if (bag_options.depth_encoding != "16UC1" && bag_options.depth_encoding != "32FC1")
    throw InputError("--depth-encoding '" + args.depth_encoding + "': expected 16UC1 or 32FC1");
  SimulationStats st = simulateOne(sc, args.run == "survey", out.path(), args.run, args.vehicle_only);
  if (args.format == "rosbag") {
    // The frames go into DIR/run.bag; the truth files (calibration.yaml, camN/groundtruth.txt,
    // cart/, truth/) stay beside it for `score`.
    const TumDatasetReader dataset(out.path());
    {
      Progress progress("rosbag");
      writeRosbag(dataset, out.path() + "/run.bag", bag_options,
                  [&](std::size_t k, std::size_t n) { progress(k, n); });
    }
    for (const auto& cam : dataset.calibration().cameras) {
      const std::string dir = out.path() + "/" + cam.name;
      for (const char* sub : {"depth", "rgb", "exr"}) fs::remove_all(dir + "/" + sub);
      for (const char* index : {"depth.txt", "rgb.txt"}) fs::remove(dir + "/" + index);
    }
    st.bytes_written = fs::file_size(out.path() + "/run.bag");
  }
  out.commit();
  if (args.vehicle_only) {
    std::printf("%s: %.1f s of %s vehicle motion in %.2f s (%.1f x real time, %.0f steps/s)\n", args.out.c_str(),
                st.motion_s, sc.world_type.c_str(), st.simulate_s, st.motion_s / st.simulate_s,
                st.motion_s / (sc.world_type == "road" ? sc.simulation.trailer.timestep_s : sc.simulation.cart.timestep_s) /
                    st.simulate_s);
    return 0;
  }
  std::printf("%s: %d rig frames (%d camera frames), %.1f simulated frames/s, %.1f MB\n",
              args.out.c_str(), st.rig_frames, st.camera_frames, st.camera_frames / st.simulate_s,
              st.bytes_written / 1e6);
  return 0;
}

namespace {
SourceOptions sourceOptions(const std::string& calibration, const std::vector<double>& intrinsics, double depth_scale) {
  SourceOptions o;
  o.calibration_path = calibration;
  if (!intrinsics.empty()) {
    if (intrinsics.size() != 4) throw InputError("--intrinsics: expected fx,fy,cx,cy");
    if (!calibration.empty()) throw InputError("--intrinsics and --calibration: give one of them");
    o.intrinsics = std::array<double, 4>{intrinsics[0], intrinsics[1], intrinsics[2], intrinsics[3]};
  }
  if (depth_scale != 0) o.depth_scale = depth_scale;
  return o;
}
}  // namespace

namespace {

/// The core's options from process's arguments.
PipelineOptions pipelineOptions(const ProcessArgs& args) {
  PipelineOptions options;
  options.method = parseRegistrationMethod(args.method);
  options.pose_graph = args.mapping == "posegraph";
  options.pose_graph_span = args.posegraph_span;
  options.skip_edge_blur_exponent = args.skip_edge_blur_exponent;
  options.use_odometry = !args.no_odometry;
  options.use_imu = !args.no_imu;
  options.use_gravity = args.gravity;
  options.use_gyro = args.gyro;
  if (!std::isnan(args.gravity_sigma_floor)) options.gravity_sigma_floor_mps2 = args.gravity_sigma_floor;
  if (!std::isnan(args.accel_bias_walk)) options.graph.accel_bias_walk = args.accel_bias_walk;
  if (!args.gyro && !(std::isnan(args.gyro_noise_density) && std::isnan(args.gyro_bias_walk)))
    throw InputError("--gyro-noise-density, --gyro-bias-walk: with --gyro only");
  if (!std::isnan(args.gyro_noise_density)) options.gyro_noise_density = args.gyro_noise_density;
  if (!std::isnan(args.gyro_bias_walk)) options.graph.gyro_bias_walk = args.gyro_bias_walk;
  if (!std::isnan(args.edge_pitch_bias_urad)) options.graph.edge_pitch_bias_sigma_rad = args.edge_pitch_bias_urad * 1e-6;
  options.odometry.subpixel_target = args.subpixel_target;
  options.refine_extrinsics = args.refine_extrinsics;
  if (args.road_profile) options.extrinsics.refine.heading_vertical_sigma_mm_per_m = 8.0;  // a trailer on its springs
  if (!std::isnan(args.max_plane_residual_mm)) options.normals.max_plane_residual_m = args.max_plane_residual_mm * 1e-3;
  if (args.plane_points) options.normals.plane_points = true;
  if (args.undistorted_grid) options.normals.undistorted_grid = true;
  if (!std::isnan(args.finest_gate_mm)) options.odometry.max_correspondence_m.back() = args.finest_gate_mm * 1e-3;
  if (!std::isnan(args.photometric_weight_mm)) options.odometry.photometric.weight_m = args.photometric_weight_mm * 1e-3;
  if (args.photometric_always) options.odometry.photometric.only_when_degenerate = false;
  options.lamp_shading_frames = std::size_t(args.lamp_shading_frames);
  options.odometry.photometric.highpass_radius_px = args.photometric_highpass_px;
  options.change_method = args.inspection;
  if (args.registration_bias.empty() && args.registration_bias_axes != kRegistrationBiasAxes)
    throw InputError("--registration-bias-axes: with --registration-bias only");
  if (!args.registration_bias.empty()) {
    if (!options.pose_graph) throw InputError("--registration-bias: for the pose graph (--mapping posegraph)");
    readRegistrationBias(args.registration_bias, args.registration_bias_axes, options);
  }
  return options;
}

}  // namespace

int commandProcess(const ProcessArgs& args) {
  std::optional<PriorMap> prior;
  if (!args.prior_map.empty()) prior.emplace(PriorMap::open(args.prior_map));
  SourceOptions source = sourceOptions(args.calibration, args.intrinsics, args.depth_scale);
  source.rig_tolerance_s = args.rig_tolerance_ms * 1e-3;
  Trajectory truth;
  if (!args.truth.empty()) truth = readTumTrajectory(args.truth);
  StagedDirectory out(args.out, kProcessMarker);
  const PipelineOptions options = pipelineOptions(args);
  const RoadProfileOptions road;
  // A survey's map is written as it is built: memory stays that of the tiles around the cart.
  const ProcessOutput o = processDataset(args.dataset, options, prior ? &*prior : nullptr, out.path(),
                                         out.path() + "/map.ply", "", args.road_profile ? &road : nullptr, source,
                                         true);
  // Trajectory metrics where the recording (or --truth) has a ground truth.
  if (truth.empty()) truth = o.truth;
  std::optional<TrajectoryMetrics> m;
  if (!truth.empty()) {
    try {
      m = evaluateTrajectory(o.result.cameras.at(0), truth);
    } catch (const InputError& e) {
      throw InputError((args.truth.empty() ? args.dataset + " (its ground truth)" : args.truth) + ": " + e.what());
    }
    json report;
    report["trajectory"] = trajectoryJson(*m, o.result.failed_frames, int(o.result.frames.size()));
    report["trajectory"]["truth"] = args.truth.empty() ? "the recording's own" : args.truth;
    report["timing"] = {{"registration_ms_per_frame", o.result.registration_ms_per_frame},
                        {"registration_ms_median", o.result.registration_ms_median}};
    report["frames"] = o.frames;
    writeJson(out.path() + "/report.json", report);
  }
  out.commit();
  std::printf("%s: %zu frames, %d failed, %zu map points, %zu detections, %.1f ms/frame registration (median %.1f)\n",
              args.out.c_str(), o.frames, o.result.failed_frames, o.result.map_points,
              o.result.detections.size(), o.result.registration_ms_per_frame, o.result.registration_ms_median);
  if (m)
    std::printf("%s: ATE %.2f mm RMSE over %d poses (%.2f m of path), RPE %.2f mm / %.3f deg per frame\n",
                args.out.c_str(), m->ate_rmse_m * 1e3, m->poses, m->path_length_m, m->rpe_trans_rmse_m * 1e3,
                m->rpe_rot_rmse_rad * 180 / M_PI);
  return 0;
}

int commandConvert(const ConvertArgs& args) {
  const SourceOptions source = sourceOptions(args.calibration, {}, args.depth_scale);
  const std::vector<std::string> bags = bagFiles(args.input);
  if (bags.empty()) throw InputError(args.input + ": no *.bag in this directory");
  const RosbagReader bag(bags, source);
  StagedDirectory out(args.out, kDatasetMarker);
  std::size_t n = 0;
  {
    Progress progress("convert");
    n = convertRosbag(bag, out.path(), [&](std::size_t k, std::size_t total) { progress(k, total); });
  }
  out.commit();
  std::string topics;
  for (const auto& t : bag.topics()) topics += " " + t.depth + (t.color.empty() ? "" : " + " + t.color);
  std::printf("%s: %zu rig frames of %zu camera(s) from%s\n", args.out.c_str(), n, bag.topics().size(), topics.c_str());
  return 0;
}

int commandScore(const ScoreArgs& args) {
  if (!fs::exists(args.dir + "/" + kProcessMarker))
    throw InputError(args.dir + ": no " + std::string(kProcessMarker) + " (not a process output)");
  json report = scoreDirectory(args.dir, args.truth, args.tolerance_m);
  const std::string path = args.dir + "/report.json";
  if (fs::exists(path)) {  // keep what `run` recorded beside the scores
    const json old = readJson(path);
    for (const char* key : {"scenario", "survey"})
      if (old.contains(key)) report[key] = old[key];
    if (old.contains("timing")) report["timing"].update(old["timing"]);
  }
  writeJson(path, report);
  writeRunReportHtml(args.dir, args.truth);
  printTable(report);
  return 0;
}

int commandScene(const SceneArgs& args) {
  const Scenario sc = loadScenario(args.scenario, args.sets);
  if (args.run != "survey" && args.run != "inspection")
    throw InputError("--run '" + args.run + "': expected survey or inspection");
  const bool road = sc.world_type == "road";
  std::string png = args.top_view_png;
  if (png.empty()) png = fs::path(args.export_ply).replace_extension(".png").string();
  // Materials are the same in every tile: take them from the first built.
  std::unique_ptr<MeshPlyStream> ply;
  std::unique_ptr<TopViewCanvas> canvas;
  double build_s = 0, mpp = 0;
  World info;
  auto add = [&](const World& part) {
    if (!ply) {
      std::vector<std::array<std::uint8_t, 3>> colors;
      for (const auto& m : part.materials)
        colors.push_back({gammaEncode8(m.albedo_rgb[0]), gammaEncode8(m.albedo_rgb[1]), gammaEncode8(m.albedo_rgb[2])});
      ply = std::make_unique<MeshPlyStream>(args.export_ply, colors);
      info = part;
      info.mesh = TriangleMesh{};
    }
    ply->append(part.mesh);
    if (part.mesh.vertices.empty()) return;
    Eigen::Vector3f lo = part.mesh.vertices[0], hi = lo;
    for (const auto& v : part.mesh.vertices) lo = lo.cwiseMin(v), hi = hi.cwiseMax(v);
    const RayCaster caster(part.mesh);
    canvas->draw(part, caster, lo.x(), hi.x(), lo.y(), hi.y());
  };
  auto progress = [](int k, int n) {
    if (n > 1) std::fprintf(stderr, "\rscene: %d/%d tiles%s", k, n, k == n ? "\n" : "");
  };
  auto timed = [&](const std::function<World()>& build) {
    const auto t0 = std::chrono::steady_clock::now();
    World w = build();
    build_s += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    return w;
  };
  if (road) {
    const double length = sc.road.length_m, half_width = sc.road.width_m / 2;
    mpp = std::max(0.002, (length + 1.0) / 4000.0);
    canvas = std::make_unique<TopViewCanvas>(-0.5, length + 0.5, -half_width, half_width, mpp);
    // Tile by tile too; the first tile carries the truth profiles of the whole road.
    const WorldTiling tiling(length, WorldWindowOptions{}.tile_m, 0.0);
    for (int k = 0; k < tiling.count(); ++k) {
      const auto [x0, x1] = tiling.bounds(k);
      const World part = timed([&] { return buildRoadWorldTile(sc.road, x0, x1, k == 0); });
      add(part);
      if (k == 0) {
        info = part;
        info.mesh = TriangleMesh{};
      }
      progress(k + 1, tiling.count());
    }
  } else {
    // Rail: tile by tile (WorldWindow's tiles), so that any length fits in memory.
    const RailWorldOptions wo = args.run == "survey" ? sc.world : sc.inspectionWorld();
    const TrackAlignment alignment(wo.alignment, wo.length_m);
    Eigen::Vector2d lo(1e9, 1e9), hi(-1e9, -1e9);
    for (double s = -kRailWorldMargin_m; s <= wo.length_m + kRailWorldMargin_m + 1e-9; s += 0.25)
      for (double y : {-2.3, 2.3}) {
        const Eigen::Vector2d p = alignment.toWorld({s, y, 0.0}).head<2>();
        lo = lo.cwiseMin(p), hi = hi.cwiseMax(p);
      }
    mpp = std::max(0.002, std::max(hi.x() - lo.x(), hi.y() - lo.y()) / 4000.0);
    canvas = std::make_unique<TopViewCanvas>(lo.x(), hi.x(), lo.y(), hi.y(), mpp);
    const WorldTiling tiling(wo.length_m, WorldWindowOptions{}.tile_m, kRailWorldMargin_m);
    for (int k = 0; k < tiling.count(); ++k) {
      const auto [x0, x1] = tiling.bounds(k);
      add(timed([&] { return buildRailWorldTile(wo, x0, x1); }));
      progress(k + 1, tiling.count());
    }
  }
  ply->commit();
  const std::string tmp = png + ".partial.png";
  if (!cv::imwrite(tmp, canvas->image())) throw std::runtime_error(png + ": cannot write");
  fs::rename(tmp, png);
  if (!args.truth_dir.empty()) writeWorldTruth(info, args.truth_dir);
  struct rusage usage;
  getrusage(RUSAGE_SELF, &usage);
  std::printf("%s: %zu triangles, %zu vertices, %zu defects; built in %.2f s; peak memory %.0f MB\n"
              "%s: top view at %.1f mm/pixel\n",
              args.export_ply.c_str(), ply->triangles(), ply->vertices(), info.defects.size(), build_s,
              usage.ru_maxrss / 1024.0, png.c_str(), mpp * 1e3);
  if (road)
    std::printf("true IRI: left wheel path %.3f m/km, right %.3f m/km (ISO 8608 class %s)\n",
                info.road.iri_left_m_per_km, info.road.iri_right_m_per_km, info.road.iso_class.c_str());
  return 0;
}

int commandRun(const RunArgs& args) {
  const Scenario sc = loadScenario(args.scenario, args.sets);
  StagedDirectory out(args.out, kRunMarker);
  const std::string d = out.path();
  const SimulationStats s1 = simulateOne(sc, true, d + "/survey", "survey");
  const SimulationStats s2 = simulateOne(sc, false, d + "/inspection", "inspection");

  // Survey: build the prior map (written as it is built), then read it back by region.
  // Inspection: localise in it and compare.
  ProcessOutput survey = processDataset(d + "/survey", sc.pipeline, nullptr, d + "/survey_estimate", d + "/map.ply",
                                        "survey", nullptr, {}, true);
  const PriorMap prior = PriorMap::open(d + "/map.ply");
  // A road's distresses are in the survey too: they come from the inspection map itself.
  PipelineOptions inspection = sc.pipeline;
  inspection.detect_changes = sc.world_type != "road";
  processDataset(d + "/inspection", inspection, &prior, d, d + "/inspection_map.ply", "inspection",
                 sc.world_type == "road" ? &sc.road_profile : nullptr, {}, true);

  json report = scoreDirectory(d, d + "/inspection", sc.match_tolerance_m);
  const json survey_score = scoreDirectory(d + "/survey_estimate", d + "/survey", sc.match_tolerance_m);
  report["map"] = mapAccuracy(prior, worldFromMap(survey_score), sc, true);
  report["meshes"] = writeMapMeshes(prior, sc.pipeline.map_voxel_m, d);
  report["survey"] = {{"trajectory", survey_score["trajectory"]},
                      {"map_points", prior.size()},
                      {"registration_ms_per_frame", survey.result.registration_ms_per_frame}};
  const auto& sim = sc.simulation;
  report["scenario"] = {{"file", sc.path}, {"name", sc.name}, {"seed", sc.seed},
                        {"world", sc.world_type}, {"length_m", sc.world.length_m},
                        {"speed_mps", sim.cart.speed_mps}, {"fps", sim.fps},
                        {"cameras", kRigCameraCount}, {"registration", sc.registration_method},
                        {"mapping", sc.mapping_global}, {"inspection", sc.inspection_method},
                        {"sets", args.sets}};
  if (!sc.registration_bias.empty()) report["scenario"]["registration_bias"] = sc.registration_bias;
  if (!sim.camera_fps.empty()) report["scenario"]["camera_fps"] = sim.camera_fps;
  const int frames = s1.camera_frames + s2.camera_frames;
  report["timing"]["sim_frames_per_s"] = frames / (s1.simulate_s + s2.simulate_s);
  report["timing"]["sim_write_s"] = s1.write_s + s2.write_s;
  report["timing"]["dataset_bytes"] = s1.bytes_written + s2.bytes_written;
  report["timing"]["survey_registration_ms_per_frame"] = survey.result.registration_ms_per_frame;
  writeJson(d + "/" + kRunMarker, report);
  writeRunReportHtml(d);
  out.commit();
  printTable(report);
  std::printf("  (report: %s/report.json, report.html)\n", args.out.c_str());
  return 0;
}

int commandErrorAccumulation(const ErrorAccumulationArgs& args) {
  const Scenario sc = loadScenario(args.scenario, args.sets);
  for (const auto& m : args.methods) {
    try {
      parseRegistrationMethod(m);
    } catch (const std::invalid_argument& e) {
      throw InputError(std::string("--methods: ") + e.what());
    }
  }
  StagedDirectory out(args.out, "error_accumulation.csv");
  const std::string d = out.path();
  simulateOne(sc, true, d + "/survey", "survey");
  const Trajectory truth = TumDatasetReader(d + "/survey").groundTruth(0);
  std::string csv = "method,mapping,frame,distance_m,pair_trans_mm,pair_rot_deg,accumulated_mm,accumulated_deg\n";
  json summary = json::array();
  std::vector<PlotSeries> lines;
  const char* colors[] = {"#1f77b4", "#aec7e8", "#d62728", "#ff9896", "#2ca02c", "#98df8a", "#9467bd", "#c5b0d5"};
  for (const auto& method : args.methods)
    for (const char* mapping : {"chain", "posegraph"}) {
      PipelineOptions po = sc.pipeline;
      po.method = parseRegistrationMethod(method);
      po.pose_graph = std::string(mapping) == "posegraph";
      const std::string label = method + "/" + mapping;
      const ProcessOutput o = processDataset(d + "/survey", po, nullptr, d + "/" + method + "_" + mapping,
                                             d + "/" + method + "_" + mapping + "/map.ply", label);
      const Trajectory& est = o.result.cameras.at(0);
      if (est.size() != truth.size()) throw std::runtime_error(label + ": trajectory and truth differ in length");
      // Each pair's error, and each pose's error relative to the first (no alignment: what
      // accumulates from the start).
      PlotSeries line{label, colors[lines.size() % 8], {}, {}};
      double dist = 0, sum_t = 0, sum_r = 0;
      for (std::size_t k = 1; k < est.size(); ++k) {
        dist += (truth[k].T.translation() - truth[k - 1].T.translation()).norm();
        const Eigen::Isometry3d de = est[k - 1].T.inverse() * est[k].T, dt = truth[k - 1].T.inverse() * truth[k].T;
        const Eigen::Isometry3d pe = dt.inverse() * de;
        const Eigen::Isometry3d ae = (truth[0].T.inverse() * truth[k].T).inverse() * (est[0].T.inverse() * est[k].T);
        const double pt = pe.translation().norm() * 1e3, pr = Eigen::AngleAxisd(pe.linear()).angle() * 180 / M_PI;
        const double at = ae.translation().norm() * 1e3, ar = Eigen::AngleAxisd(ae.linear()).angle() * 180 / M_PI;
        sum_t += pt, sum_r += pr;
        char row[256];
        std::snprintf(row, sizeof row, "%s,%s,%zu,%.4f,%.4f,%.5f,%.4f,%.5f\n", method.c_str(), mapping, k, dist, pt, pr,
                      at, ar);
        csv += row;
        line.x.push_back(dist), line.y.push_back(at);
      }
      const double n = double(est.size() - 1);
      summary.push_back({{"method", method}, {"mapping", mapping}, {"pairs", int(n)},
                         {"pair_trans_mean_mm", sum_t / n}, {"pair_rot_mean_deg", sum_r / n},
                         {"final_accumulated_mm", line.y.empty() ? 0.0 : line.y.back()},
                         {"max_accumulated_mm", line.y.empty() ? 0.0 : *std::max_element(line.y.begin(), line.y.end())},
                         {"failed_frames", o.result.failed_frames}});
      lines.push_back(line);
    }
  writeText(d + "/error_accumulation.csv", csv);
  writeJson(d + "/error_accumulation.json",
            {{"scenario", sc.path}, {"distance_m", lines.empty() || lines[0].x.empty() ? 0.0 : lines[0].x.back()},
             {"thesis", {{"pair_trans_mean_mm", 6.9}, {"pair_rot_mean_deg", 2.2},
                         {"note", "its pairwise errors after manual drift correction (sec. 5.1)"}}},
             {"runs", summary}});
  {
    AtomicOfstream svg(d + "/error_accumulation.svg");
    svg.stream() << svgLinePlot(lines, "distance travelled (m)", "position error from the start (mm)", 900, 420);
    svg.commit();
  }
  fs::remove_all(d + "/survey");  // the frames; the trajectories and maps stay
  out.commit();
  std::printf("%-18s %6s %14s %14s %14s %8s\n", "method/mapping", "pairs", "pair err (mm)", "pair err (deg)",
              "final (mm)", "failed");
  for (const auto& r : summary)
    std::printf("%-18s %6d %14.2f %14.4f %14.2f %8d\n",
                (r["method"].get<std::string>() + "/" + r["mapping"].get<std::string>()).c_str(), r["pairs"].get<int>(),
                r["pair_trans_mean_mm"].get<double>(), r["pair_rot_mean_deg"].get<double>(),
                r["final_accumulated_mm"].get<double>(), r["failed_frames"].get<int>());
  std::printf("thesis (its pairs after manual correction): 6.9 mm, 2.2 deg; written to %s/error_accumulation.{csv,json,svg}\n",
              args.out.c_str());
  return 0;
}

namespace {

/// The rig's true pose at each rig frame of a recording: the cart's truth at its time where the
/// recording has it (`cart/groundtruth.txt`: right whatever the calibration says), else the
/// truth of the first of its cameras that has one at the frame's time stamp, less that camera's
/// extrinsic.
std::function<Eigen::Isometry3d(const RigFrame&, std::size_t)> rigTruth(const std::string& dataset,
                                                                         const FrameSource& source) {
  Trajectory cart;
  if (fs::is_regular_file(dataset + "/cart/groundtruth.txt")) cart = readTumTrajectory(dataset + "/cart/groundtruth.txt");
  std::vector<Trajectory> truth(source.calibration().cameras.size());
  for (std::size_t c = 0; c < truth.size(); ++c) truth[c] = source.groundTruth(int(c));
  const RigCalibration calibration = source.calibration();
  return [dataset, cart = std::move(cart), truth = std::move(truth), calibration](const RigFrame& rig,
                                                                                  std::size_t index) {
    if (!cart.empty() && !rig.frames.empty()) {
      const double t = rig.frames.front().t - calibration.cameras.at(rig.frames.front().camera).clock_offset_s;
      if (t >= cart.front().t && t <= cart.back().t) return interpolatePose(cart, t);
    }
    for (const Frame& f : rig.frames)
      if (const TimedPose* p = nearestPose(truth.at(f.camera), f.t, 1e-3))
        return Eigen::Isometry3d(p->T * calibration.cameras.at(f.camera).T_cart_cam.inverse());
    throw InputError(dataset + ": rig frame " + std::to_string(index) +
                     " has no ground-truth pose (camN/groundtruth.txt at its time stamp)");
  };
}

}  // namespace

int commandPairBias(const PairBiasArgs& args) {
  const bool two_draws = !args.source_dataset.empty();
  if (args.step < 1) throw InputError("--step: expected 1 or more");
  if (args.gaps.empty()) throw InputError("--gaps: expected at least one gap");
  for (int g : args.gaps)
    if (g == 0 && !two_draws)
      throw InputError("--gaps: 0 pairs a frame with itself; it needs a second recording (--source)");
  const std::unique_ptr<FrameSource> source = openFrameSource(args.dataset);
  const std::unique_ptr<FrameSource> other = two_draws ? openFrameSource(args.source_dataset) : nullptr;
  const FrameSource& sources = two_draws ? *other : *source;
  RigCalibration calibration = source->calibration();
  const int cameras = static_cast<int>(calibration.cameras.size());
  if (args.camera >= cameras)
    throw InputError("--camera: " + std::to_string(args.camera) + " but " + args.dataset + " has " +
                     std::to_string(cameras) + " cameras");
  if (two_draws && sources.calibration().cameras.size() != calibration.cameras.size())
    throw InputError("--source: " + args.source_dataset + " has " + std::to_string(sources.calibration().cameras.size()) +
                     " cameras, " + args.dataset + " " + std::to_string(cameras));
  const auto targetTruth = rigTruth(args.dataset, *source);
  const auto otherTruth = two_draws ? rigTruth(args.source_dataset, sources) : nullptr;
  const auto& sourceTruth = two_draws ? otherTruth : targetTruth;
  const std::size_t frames = std::min(source->size(), sources.size());
  // Negative gaps pair each frame with an earlier one: the same pairs registered backwards.
  const int min_gap = std::min(0, *std::min_element(args.gaps.begin(), args.gaps.end()));
  const int max_gap = std::max(-min_gap, *std::max_element(args.gaps.begin(), args.gaps.end()));
  if (frames <= std::size_t(max_gap))
    throw InputError(args.dataset + ": " + std::to_string(frames) + " rig frames, too few for a gap of " +
                     std::to_string(max_gap));
  PipelineOptions po;
  if (!std::isnan(args.max_plane_residual_mm)) po.normals.max_plane_residual_m = args.max_plane_residual_mm * 1e-3;
  if (args.plane_points) po.normals.plane_points = true;
  if (args.undistorted_grid) po.normals.undistorted_grid = true;
  IcpOptions icp = po.odometry;
  icp.subpixel_target = args.subpixel_target;
  if (!std::isnan(args.finest_gate_mm)) icp.max_correspondence_m.back() = args.finest_gate_mm * 1e-3;
  if (args.photometric_always) icp.photometric.only_when_degenerate = false;
  icp.photometric.highpass_radius_px = args.photometric_highpass_px;
  if (args.lamp_shading_frames > 0 && icp.photometric.enabled())
    estimateLampShading(*source, calibration, std::size_t(args.lamp_shading_frames));
  // From the truth the first step is the bias itself, far below the pipeline's stopping step:
  // converge fully, so that the pose is the objective's minimum.
  icp.convergence_step = 1e-10;
  icp.max_iterations_per_level = 50;
  const auto view = [&](const RigFrame& rig) {
    RigView v = makeRigView(rig, calibration, po.normals);
    if (args.camera < 0) return v;
    RigView one;
    for (std::size_t k = 0; k < v.clouds.size(); ++k)
      if (v.cameras[k] == args.camera) one.append(v, k);
    return one;
  };
  StagedDirectory out(args.out, "pair_bias.csv");
  const std::string d = out.path();
  std::string csv = "gap,frame,distance_m,baseline_m,ok,ex_um,ey_um,ez_um,roll_urad,pitch_urad,yaw_urad\n";
  using Vec6 = Eigen::Matrix<double, 6, 1>;
  // Per gap: the registered pairs' errors and summed baselines, and the pairs that failed.
  struct GapPairs {
    std::vector<Vec6> errors;
    double baseline_m = 0;
    int failed = 0;
  };
  std::map<int, GapPairs> gaps;
  const Eigen::Isometry3d start = targetTruth(source->read(0), 0);
  Progress progress("pair-bias");
  std::size_t opened = 0, total = (frames - 1) / std::size_t(args.step) + 1;
  // Each rig frame read and prepared once, with its true pose, while some pair still needs it
  // (targets and sources apart when the sources come from the second recording).
  using Prepared = std::map<std::size_t, std::pair<RigView, Eigen::Isometry3d>>;
  Prepared prepared_targets, prepared_sources;
  const auto frameAt = [&](bool as_source, std::size_t k) -> const std::pair<RigView, Eigen::Isometry3d>& {
    const bool second = as_source && two_draws;
    Prepared& prepared = second ? prepared_sources : prepared_targets;
    auto it = prepared.find(k);
    if (it == prepared.end()) {
      const RigFrame rig = (second ? sources : *source).read(k);
      it = prepared.emplace(k, std::make_pair(view(rig), (second ? sourceTruth : targetTruth)(rig, k))).first;
    }
    return it->second;
  };
  for (std::size_t i = 0; i < frames; i += std::size_t(args.step), ++opened) {
    progress(opened, total);
    const std::size_t first = i >= std::size_t(-min_gap) ? i - std::size_t(-min_gap) : 0;  // still needed
    prepared_targets.erase(prepared_targets.begin(), prepared_targets.lower_bound(first));
    prepared_sources.erase(prepared_sources.begin(), prepared_sources.lower_bound(first));
    const auto& [tv, T_target] = frameAt(false, i);
    for (int gap : args.gaps) {
      const long k = long(i) + gap;
      if (k < 0 || k >= long(frames)) continue;
      const auto& [sv, T_source] = frameAt(true, std::size_t(k));
      if (sv.clouds.empty() || sv.clouds.size() != tv.clouds.size()) continue;  // cameras at their own rates
      const RegistrationResult r = registerToFrame(sv, tv, T_target, T_source, icp);
      // The estimate's relative pose against the true one, in the target's cart frame.
      const Eigen::Isometry3d true_rel = T_target.inverse() * T_source;
      const Eigen::Isometry3d E = true_rel.inverse() * (T_target.inverse() * r.T_map_cart);
      const Eigen::AngleAxisd aa(E.linear());
      Vec6 e;
      e.head<3>() = true_rel.linear() * E.translation() * 1e6;
      e.tail<3>() = true_rel.linear() * (aa.axis() * aa.angle()) * 1e6;
      // The statistics are the registered pairs'; a failed one is counted (and in the CSV).
      GapPairs& g = gaps[gap];
      if (r.ok) {
        g.errors.push_back(e);
        g.baseline_m += true_rel.translation().norm();
      } else {
        ++g.failed;
      }
      char row[256];
      std::snprintf(row, sizeof row, "%d,%zu,%.4f,%.4f,%d,%.3f,%.3f,%.3f,%.3f,%.3f,%.3f\n", gap, i,
                    (T_target.translation() - start.translation()).norm(), true_rel.translation().norm(),
                    r.ok ? 1 : 0, e[0], e[1], e[2], e[3], e[4], e[5]);
      csv += row;
    }
  }
  progress(total, total);
  json runs = json::array();
  std::printf("%4s %6s %6s %9s | %-48s | %-48s\n", "gap", "pairs", "failed", "baseline",
              "mean error: x y z (um), roll pitch yaw (urad)", "standard error of the mean");
  for (const auto& [gap, g] : gaps) {
    const ErrorStatistics s = errorStatistics(g.errors);
    const int count = s.count + g.failed;
    const double n = double(s.count), baseline = n > 0 ? g.baseline_m / n : 0.0;
    const Vec6 mean = s.mean, sd = s.std(), sem = s.sem();
    // None registered: no statistics (null).
    const auto arr = [&](const Vec6& v) { return n > 0 ? json(std::vector<double>(v.data(), v.data() + 6)) : json(); };
    runs.push_back({{"gap", gap}, {"pairs", count}, {"failed", g.failed},
                    {"baseline_m", n > 0 ? json(baseline) : json()},
                    {"axes", {"x_um", "y_um", "z_um", "roll_urad", "pitch_urad", "yaw_urad"}},
                    {"mean", arr(mean)}, {"std", arr(sd)}, {"sem", arr(sem)}});
    std::printf("%4d %6d %6d %7.3f m | %7.2f %7.2f %7.2f  %7.2f %7.2f %7.2f | %7.2f %7.2f %7.2f  %7.2f %7.2f %7.2f\n", gap,
                count, g.failed, baseline, mean[0], mean[1], mean[2], mean[3], mean[4], mean[5], sem[0], sem[1],
                sem[2], sem[3], sem[4], sem[5]);
  }
  writeText(d + "/pair_bias.csv", csv);
  writeJson(d + "/pair_bias.json", {{"dataset", args.dataset}, {"source_dataset", args.source_dataset},
                                    {"step", args.step},
                                    {"subpixel_target", args.subpixel_target},
                                    {"plane_points", po.normals.plane_points}, {"camera", args.camera},
                                    {"undistorted_grid", po.normals.undistorted_grid},
                                    {"max_plane_residual_mm", po.normals.max_plane_residual_m * 1e3},
                                    {"finest_gate_mm", icp.max_correspondence_m.back() * 1e3},
                                    {"photometric_always", !icp.photometric.only_when_degenerate},
                                    {"lamp_shading_frames", args.lamp_shading_frames},
                                    {"photometric_highpass_px", icp.photometric.highpass_radius_px},
                                    {"error", "estimate less truth, in the target's cart frame (x along the track, y left, z up)"},
                                    {"gaps", runs}});
  out.commit();
  return 0;
}

namespace {

using Vec6 = Eigen::Matrix<double, 6, 1>;

}  // namespace

int commandGraphOracle(const GraphOracleArgs& args) {
  static const std::vector<std::string> kModes = {"measured", "debiased", "bias", "noise", "truth"};
  if (args.modes.empty()) throw InputError("--modes: expected at least one of measured debiased bias noise truth");
  for (const auto& m : args.modes)
    if (std::find(kModes.begin(), kModes.end(), m) == kModes.end())
      throw InputError("--modes: unknown mode '" + m + "' (measured, debiased, bias, noise, truth)");
  const std::string& dataset = args.process.dataset;
  const std::string cart_path = dataset + "/cart/groundtruth.txt";
  if (!fs::is_regular_file(cart_path))
    throw InputError(dataset + ": no cart/groundtruth.txt (the experiment needs the cart's true poses)");
  const Trajectory cart_truth = readTumTrajectory(cart_path);
  SourceOptions source_options;
  source_options.rig_tolerance_s = args.process.rig_tolerance_ms * 1e-3;
  const std::unique_ptr<FrameSource> source = openFrameSource(dataset, source_options);
  const RigCalibration& calib = source->calibration();
  std::vector<Trajectory> camera_truth(calib.cameras.size());
  for (std::size_t c = 0; c < calib.cameras.size(); ++c) camera_truth[c] = source->groundTruth(int(c));
  if (camera_truth[0].empty()) throw InputError(dataset + ": no cam0 ground truth");
  ProcessArgs process_args = args.process;
  process_args.mapping = "posegraph";
  const PipelineOptions po = pipelineOptions(process_args);
  StagedDirectory out(args.process.out, "graph_oracle.json");
  const std::string d = out.path();

  // The run as process runs it, its graph kept as built.
  std::optional<PoseGraph> built;
  RunResult run;
  {
    Progress progress("graph-oracle");
    try {
      run = processRun(*source, po, nullptr, [&](std::size_t k, std::size_t n) { progress(k, n); },
                       [](const std::vector<MapPoint>&) {}, {}, [&](const PoseGraph& g) { built = g; });
    } catch (const InputError& e) {
      throw InputError(dataset + ": " + e.what());
    }
  }
  if (!built) throw InputError(dataset + ": no pose graph was built");
  for (std::size_t c = 0; c < calib.cameras.size(); ++c)
    if (run.cameras[c].size() != run.cart.size())
      throw InputError(dataset + ": " + calib.cameras[c].name + " has " + std::to_string(run.cameras[c].size()) +
                       " frames for " + std::to_string(run.cart.size()) +
                       " rig frames (cameras at their own rates are not supported here)");
  std::vector<Eigen::Isometry3d> truth(run.cart.size());
  for (std::size_t k = 0; k < run.cart.size(); ++k) {
    const double t = run.cart[k].t;
    if (t < cart_truth.front().t || t > cart_truth.back().t)
      throw InputError(cart_path + ": no true pose at rig frame " + std::to_string(k) + " (t=" + formatTimestamp(t) + ")");
    truth[k] = interpolatePose(cart_truth, t);
  }

  // Each registration edge's error from the truth (pose i's frame), and their statistics per gap.
  const std::vector<RelativeEdge>& edges = built->relativeEdges();
  std::vector<Vec6> error(edges.size(), Vec6::Zero());
  std::vector<Eigen::Isometry3d> true_edge(edges.size());
  struct GapStats {
    std::vector<Vec6> errors;
    double baseline_m = 0;
    ErrorStatistics error;  // of `errors`
  };
  std::map<int, GapStats> gaps;
  for (std::size_t k = 0; k < edges.size(); ++k) {
    const RelativeEdge& e = edges[k];
    true_edge[k] = truth[e.j].inverse() * truth[e.i];
    if (e.source != RelativeSource::registration) continue;
    error[k] = logTwist(true_edge[k].inverse() * e.T_j_i);
    GapStats& g = gaps[e.i - e.j];
    g.errors.push_back(error[k]);
    g.baseline_m += true_edge[k].translation().norm();
  }
  for (auto& [gap, g] : gaps) {
    g.error = errorStatistics(g.errors);
    g.baseline_m /= g.error.count;
  }

  json gap_rows = json::array();
  std::printf("registration edges against the truth (pose i's cart frame; x along the track, y left, z up)\n");
  std::printf("%4s %6s | %-46s | %-46s\n", "gap", "edges", "mean: roll pitch yaw (urad), x y z (um)", "std");
  for (const auto& [gap, g] : gaps) {
    Vec6 mean = g.error.mean * 1e6, sd = g.error.std() * 1e6;
    std::printf("%4d %6d | %7.2f %7.2f %7.2f  %7.2f %7.2f %7.2f | %7.2f %7.2f %7.2f  %7.2f %7.2f %7.2f\n", gap, g.error.count,
                mean[0], mean[1], mean[2], mean[3], mean[4], mean[5], sd[0], sd[1], sd[2], sd[3], sd[4], sd[5]);
    gap_rows.push_back({{"gap", gap}, {"edges", g.error.count},
                        {"axes", {"roll_urad", "pitch_urad", "yaw_urad", "x_um", "y_um", "z_um"}},
                        {"mean", std::vector<double>(mean.data(), mean.data() + 6)},
                        {"std", std::vector<double>(sd.data(), sd.data() + 6)}});
  }

  // The registrations' bias per gap for later runs (process --registration-bias): what this
  // run's edges measured against the truth, plus what was taken off them already.
  json bias_rows = json::array();
  for (const auto& [gap, g] : gaps) {
    const auto applied = po.registration_bias.find(gap);
    const Vec6 b = applied == po.registration_bias.end() ? g.error.mean : Vec6(applied->second + g.error.mean);
    const Vec6 sem = g.error.sem();
    bias_rows.push_back({{"gap", gap}, {"edges", g.error.count}, {"baseline_m", g.baseline_m},
                         {"rotation_rad", {b[0], b[1], b[2]}}, {"translation_m", {b[3], b[4], b[5]}},
                         {"rotation_sem_rad", {sem[0], sem[1], sem[2]}}, {"translation_sem_m", {sem[3], sem[4], sem[5]}}});
  }
  writeJson(d + "/registration_bias.json",
            {{"what", "each registration edge's mean error against the truth, by the frames it spans (gap)"},
             {"error", "logTwist(T_true^-1 T_measured) in the later frame's cart frame (x along the track, y left, "
                       "z up): rotation vector then translation"},
             {"dataset", dataset}, {"rig_frames", run.cart.size()}, {"posegraph_span", po.pose_graph_span},
             {"registration", registrationBiasConditions(po)}, {"gaps", bias_rows}});

  std::map<int, Eigen::Matrix<double, 6, 6>> chol;  // the noise mode's draws: each length's covariance
  for (const auto& [gap, g] : gaps) chol[gap] = g.error.covariance.llt().matrixL();
  json modes = json::object();
  std::printf("\n%-9s %9s %9s %9s %9s %11s %9s\n", "edges", "ATE mm", "along mm", "across mm", "up mm", "drift %", "RPE mm");
  for (const std::string& mode : args.modes) {
    PoseGraph graph = *built;
    for (std::size_t k = 0; k < edges.size(); ++k) {
      const RelativeEdge& e = edges[k];
      if (e.source != RelativeSource::registration || mode == "measured") continue;
      const GapStats& g = gaps.at(e.i - e.j);
      Vec6 v = Vec6::Zero();
      if (mode == "debiased") v = error[k] - g.error.mean;
      else if (mode == "bias") v = g.error.mean;
      else if (mode == "noise") {
        Vec6 z;  // keyed by the seed, the edge and the axis: the same draws in any mode order
        for (int a = 0; a < 6; ++a) z[a] = normalDeviate(splitmix64(args.seed) ^ (6 * std::uint64_t(k) + a));
        v = chol.at(e.i - e.j) * z;
      }
      graph.setRelativeMeasurement(k, true_edge[k] * expTwist(v));
    }
    const PoseGraphSummary summary = graph.optimize(po.graph);
    json pitch_bias = json::object();
    for (const auto& [group, b] : summary.edge_pitch_bias) {
      std::printf("  %s: gap %d pitch bias %.2f urad\n", mode.c_str(), group, b * 1e6);
      pitch_bias[std::to_string(group)] = b * 1e6;
    }
    std::vector<Trajectory> cams(calib.cameras.size());
    for (std::size_t k = 0; k < run.cart.size(); ++k)
      for (std::size_t c = 0; c < cams.size(); ++c)
        cams[c].push_back({run.cameras[c][k].t, graph.pose(int(k)) * calib.cameras[c].T_cart_cam});
    for (std::size_t c = 0; c < cams.size(); ++c) {
      fs::create_directories(d + "/" + mode + "/" + calib.cameras[c].name);
      writeTumTrajectory(d + "/" + mode + "/" + calib.cameras[c].name + "/trajectory.txt", cams[c],
                         "camera pose from the pose graph with its registration edges " + mode + " (graph-oracle)");
    }
    const TrajectoryMetrics m = evaluateTrajectory(cams[0], camera_truth[0]);
    // The error along world x, y, z with positions and orientations aligned (the track runs
    // along x): as scripts/trajectory_error.py splits it.
    Eigen::Vector3d sq = Eigen::Vector3d::Zero();
    int n = 0;
    for (const TimedPose& p : cams[0])
      if (const TimedPose* t = nearestPose(camera_truth[0], p.t, 0.01)) {
        const Eigen::Vector3d e = m.T_truth_estimate_full * p.T.translation() - t->T.translation();
        sq += e.cwiseProduct(e);
        ++n;
      }
    const Eigen::Vector3d rms = (sq / std::max(1, n)).cwiseSqrt() * 1e3;
    std::printf("%-9s %9.3f %9.2f %9.2f %9.2f %+11.4f %9.3f\n", mode.c_str(), m.ate_rmse_m * 1e3, rms.x(), rms.y(),
                rms.z(), m.along_track_drift_percent, m.rpe_trans_rmse_m * 1e3);
    modes[mode] = {{"ate_mm", m.ate_rmse_m * 1e3}, {"along_mm", rms.x()}, {"across_mm", rms.y()}, {"up_mm", rms.z()},
                   {"along_track_drift_percent", m.along_track_drift_percent},
                   {"rpe_trans_mm", m.rpe_trans_rmse_m * 1e3}, {"rpe_rot_deg", m.rpe_rot_rmse_rad * 180 / M_PI},
                   {"rpe_1m_rot_deg", m.rpe_1m_rot_rmse_rad * 180 / M_PI},
                   {"solver_iterations", summary.iterations}, {"converged", summary.converged}};
    if (!pitch_bias.empty()) modes[mode]["edge_pitch_bias_urad"] = pitch_bias;
  }
  writeJson(d + "/graph_oracle.json",
            {{"dataset", dataset}, {"posegraph_span", po.pose_graph_span}, {"gravity", po.use_gravity},
             {"gyro", po.use_gyro}, {"odometry", po.use_odometry}, {"plane_points", po.normals.plane_points},
             {"undistorted_grid", po.normals.undistorted_grid},
             {"gravity_sigma_floor_mps2", po.gravity_sigma_floor_mps2}, {"accel_bias_walk", po.graph.accel_bias_walk},
             {"gyro_noise_density", po.gyro_noise_density}, {"gyro_bias_walk", po.graph.gyro_bias_walk},
             {"edge_pitch_bias_sigma_urad", po.graph.edge_pitch_bias_sigma_rad * 1e6},
             {"subpixel_target", po.odometry.subpixel_target}, {"seed", args.seed},
             {"registration_bias", args.process.registration_bias},
             {"registration_bias_axes", args.process.registration_bias_axes},
             {"rig_frames", run.cart.size()}, {"failed_frames", run.failed_frames},
             {"edges", {{"registration", std::accumulate(gaps.begin(), gaps.end(), 0,
                                                         [](int a, const auto& g) { return a + g.second.error.count; })},
                        {"all_relative", edges.size()}, {"gravity", run.gravity_edges}, {"gyro", run.gyro_edges}}},
             {"modes_meaning",
              {{"measured", "the registration edges as measured"},
               {"debiased", "each edge's error less its gap's mean error: the noise kept, the bias gone"},
               {"bias", "every edge of a gap off the truth by the gap's mean error: the bias alone"},
               {"noise", "each edge off the truth by an independent draw of its gap's error covariance"},
               {"truth", "every registration edge exact"}}},
             {"gaps", gap_rows},
             {"modes", modes}});
  out.commit();
  return 0;
}

int commandCalibrateExtrinsics(const CalibrateExtrinsicsArgs& args) {
  const std::unique_ptr<FrameSource> source = openFrameSource(args.dataset, sourceOptions(args.calibration, {}, 0));
  ExtrinsicCalibrationOptions options;
  options.gap = args.gap;
  options.step = args.step;
  options.refine.prior_rotation_deg = args.prior_deg;
  options.refine.prior_translation_mm = args.prior_mm;
  options.refine.heading_sigma_mm_per_m = args.heading_sigma_mm_per_m;
  options.refine.heading_vertical_sigma_mm_per_m = args.heading_vertical_sigma_mm_per_m;
  options.ground_plane = !args.no_ground_plane;
  std::string error;
  if (!options.IsValid(&error)) throw InputError(error);
  const auto truth = trueExtrinsics(args.dataset, *source);
  StagedDirectory out(args.out, "extrinsics.json");
  ExtrinsicCalibrationResult r;
  {
    Progress progress("calibrate-extrinsics");
    const PipelineOptions pipeline;
    try {
      r = calibrateExtrinsics(*source, options, pipeline.normals, pipeline.odometry, std::ref(progress));
    } catch (const InputError& e) {
      throw InputError(args.dataset + ": " + e.what());
    }
  }
  const json report =
      writeExtrinsics(out.path(), "calibration.yaml", args.dataset, source->calibration(), r, options, truth);
  printExtrinsics(report);
  out.commit();
  return 0;
}

int commandRoadRoughness(const RoadRoughnessArgs& args) {
  if (args.classes.empty()) throw InputError("--classes: at least one ISO 8608 class");
  for (std::size_t i = 0; i < args.classes.size(); ++i)
    for (std::size_t j = 0; j < i; ++j)
      if (args.classes[i] == args.classes[j]) throw InputError("--classes: " + args.classes[i] + " given twice");
  std::vector<Scenario> scenarios;  // all checked before anything runs
  for (const auto& k : args.classes) {
    std::vector<std::string> sets = args.sets;
    sets.push_back("world.iso_class=" + k);
    scenarios.push_back(loadScenario(args.scenario, sets));
    if (scenarios.back().world_type != "road") throw InputError(args.scenario + ": world.type must be road");
  }
  StagedDirectory out(args.out, "road_roughness.csv");
  const std::string d = out.path();
  std::string csv = "class,path,iri_m_per_km,truth_iri_m_per_km,error_percent,profile_rms_error_mm,plane_a_m,plane_b,plane_c,ate_mm\n";
  json runs = json::array();
  std::vector<std::pair<double, double>> iri_pairs;  // (truth, measured) per class and path
  const char* colors[] = {"#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b", "#e377c2", "#7f7f7f"};
  for (std::size_t c = 0; c < scenarios.size(); ++c) {
    const Scenario& sc = scenarios[c];
    const std::string k = args.classes[c], dir = d + "/" + k;
    simulateOne(sc, true, dir + "/data", "class " + k);
    processDataset(dir + "/data", sc.pipeline, nullptr, dir, dir + "/map.ply", "class " + k, &sc.road_profile, {}, true);
    const json report = scoreDirectory(dir, dir + "/data", sc.match_tolerance_m);
    const json process = readJson(dir + "/process.json");
    const json& r = report.at("roughness");
    const json& plane = process.at("roughness").at("plane");
    // The measured and true profiles at the measured stations (as scored), each less its own
    // line: what fig. 6.7 shows.
    const auto [header, rows] = readNumericCsv(dir + "/road_profile.csv");
    const auto [truth_header, truth_rows] = readNumericCsv(dir + "/data/truth/road_profile.csv");
    const double x0 = r.at("x_first_m").get<double>(), x1 = r.at("x_last_m").get<double>();
    std::vector<PlotSeries> profiles;
    std::string profile_csv = "x_m,z_left_mm,truth_left_mm,z_right_mm,truth_right_mm\n";
    std::vector<std::array<double, 5>> table(rows.size());
    for (int p = 0; p < 2; ++p) {
      std::vector<double> xs(rows.size()), z(rows.size()), t(rows.size());
      for (std::size_t i = 0; i < rows.size(); ++i) {
        xs[i] = x0 + (x1 - x0) * double(i) / double(rows.size() - 1);
        z[i] = rows[i][1 + p], t[i] = profileAt(truth_rows, xs[i], p);
      }
      for (auto* v : {&z, &t}) {
        const Eigen::VectorXd d = lessItsLine(xs, *v) * 1e3;
        v->assign(d.data(), d.data() + d.size());
      }
      const double offset = p == 0 ? 0.0 : -20.0;  // right path drawn 20 mm below
      PlotSeries meas{std::string(p ? "right (-20 mm)" : "left") + " measured", colors[2 * p], xs, z};
      PlotSeries truth{std::string(p ? "right (-20 mm)" : "left") + " true", colors[2 * p + 1], xs, t};
      for (std::size_t i = 0; i < xs.size(); ++i) {
        table[i][0] = xs[i], table[i][1 + 2 * p] = z[i], table[i][2 + 2 * p] = t[i];
        meas.y[i] += offset, truth.y[i] += offset;
      }
      profiles.push_back(std::move(meas));
      profiles.push_back(std::move(truth));
      const std::string side = p ? "right" : "left";
      char row[320];
      std::snprintf(row, sizeof row, "%s,%s,%.4f,%.4f,%.3f,%.4f,%.6f,%.7f,%.7f,%.4f\n", k.c_str(), side.c_str(),
                    r.at("iri_" + side + "_m_per_km").get<double>(), r.at("truth_iri_" + side + "_m_per_km").get<double>(),
                    r.at("iri_" + side + "_error_percent").get<double>(),
                    r.at("profile_" + side + "_rms_error_mm").get<double>(), plane.at("a").get<double>(),
                    plane.at("b").get<double>(), plane.at("c").get<double>(),
                    report.at("trajectory").at("ate_rmse_m").get<double>() * 1e3);
      csv += row;
    }
    for (const auto& t : table) {
      char row[160];
      std::snprintf(row, sizeof row, "%.3f,%.4f,%.4f,%.4f,%.4f\n", t[0], t[1], t[2], t[3], t[4]);
      profile_csv += row;
    }
    writeText(dir + "/profiles.csv", profile_csv);
    {
      AtomicOfstream svg(dir + "/profiles.svg");
      svg.stream() << svgLinePlot(profiles, "distance along the road (m)",
                                  "profile less its line (mm)", 900, 360);
      svg.commit();
    }
    for (const char* side : {"left", "right"})
      iri_pairs.emplace_back(r.at(std::string("truth_iri_") + side + "_m_per_km").get<double>(),
                             r.at(std::string("iri_") + side + "_m_per_km").get<double>());
    runs.push_back({{"class", k}, {"roughness", r}, {"plane", plane}, {"trajectory", report.at("trajectory")}});
    fs::remove_all(dir + "/data/cam0"), fs::remove_all(dir + "/data/cam1");  // the frames; truth and estimate stay
  }
  writeText(d + "/road_roughness.csv", csv);
  writeJson(d + "/road_roughness.json", {{"scenario", args.scenario}, {"sets", args.sets}, {"runs", runs}});
  {
    AtomicOfstream svg(d + "/road_roughness.svg");
    std::sort(iri_pairs.begin(), iri_pairs.end());
    PlotSeries measured{"measured", colors[0], {}, {}}, ideal{"truth (y = x)", colors[1], {}, {}};
    for (const auto& [t, m] : iri_pairs) measured.x.push_back(t), measured.y.push_back(m), ideal.x.push_back(t), ideal.y.push_back(t);
    svg.stream() << svgLinePlot({measured, ideal}, "true IRI (m/km), every class and wheel path", "measured IRI (m/km)",
                                900, 360);
    svg.commit();
  }
  out.commit();
  std::printf("%-6s %-6s %12s %12s %9s %12s\n", "class", "path", "IRI (m/km)", "truth", "error %", "profile mm");
  for (const auto& run : runs)
    for (const char* side : {"left", "right"}) {
      const json& r = run["roughness"];
      const std::string s = side;
      std::printf("%-6s %-6s %12.3f %12.3f %+9.2f %12.3f\n", run["class"].get<std::string>().c_str(), side,
                  r["iri_" + s + "_m_per_km"].get<double>(), r["truth_iri_" + s + "_m_per_km"].get<double>(),
                  r["iri_" + s + "_error_percent"].get<double>(), r["profile_" + s + "_rms_error_mm"].get<double>());
    }
  std::printf("written to %s/road_roughness.{csv,json,svg} and CLASS/profiles.{csv,svg}\n", args.out.c_str());
  return 0;
}

int commandRailheadReliability(const RailheadReliabilityArgs& args) {
  if (args.runs < 2) throw InputError("--runs " + std::to_string(args.runs) + ": at least 2 runs");
  if (!(args.segment_m > 0)) throw InputError("--segment: must be > 0");
  StagedDirectory out(args.out, "railhead_reliability.csv");
  const std::string d = out.path();
  const char* sections[] = {"left", "centre", "right"};
  std::string csv = "run,rail,section,x0_m,points,mean_mm,std_mm\n";
  // (section 0-2, or 3: the whole railhead) x segment: the stds of every run and rail.
  std::map<std::pair<int, int>, std::vector<double>> stds;
  int segments = 0;
  for (int k = 0; k < args.runs; ++k) {
    std::vector<std::string> sets = args.sets;
    sets.push_back("sensor.noise_seed=" + std::to_string(k + 1));
    const Scenario sc = loadScenario(args.scenario, sets);
    if (sc.world_type != "rail") throw InputError(sc.path + ": railhead-reliability needs a rail world");
    if (!TrackAlignment(sc.world.alignment, sc.world.length_m).identity())
      throw InputError(sc.path + ": railhead-reliability needs a straight track (world.curves, .grade)");
    const std::string ds = d + "/run" + std::to_string(k);
    const std::string label = "run " + std::to_string(k + 1) + "/" + std::to_string(args.runs);
    simulateOne(sc, true, ds, label);
    const ProcessOutput po = processDataset(ds, sc.pipeline, nullptr, ds + "_estimate", ds + "_map.ply", label);
    const json score = scoreDirectory(ds + "_estimate", ds, sc.match_tolerance_m);
    const SurfaceDeviations dev = surfaceDeviations(po.result.map, worldFromMap(score), sc, true);
    const RailGeometry g = buildRailWorldTile(sc.world, 0.0, 1.0).rail;
    segments = int(std::ceil(sc.world.length_m / args.segment_m));
    struct Acc {
      double n = 0, sum = 0, sq = 0;
    };
    std::map<std::tuple<int, int, int>, Acc> acc;  // rail, section (3: whole), segment
    for (std::size_t i = 0; i < dev.d.size(); ++i) {
      const Eigen::Vector3f& p = dev.p_world[i];
      if (std::isnan(dev.d[i]) || p.x() < 0 || p.x() >= sc.world.length_m) continue;
      if (p.z() < g.rail_top_z_m + g.railDip(p.x()) - 0.012) continue;  // the railhead's top only
      for (int r = 0; r < 2; ++r) {
        const double u = p.y() - g.rail_center_y_m[r];
        if (std::abs(u) > g.head_width_m / 2) continue;
        const int section = u > g.head_width_m / 6 ? 0 : u < -g.head_width_m / 6 ? 2 : 1;  // left: +y
        const int seg = int(p.x() / args.segment_m);
        for (int sct : {section, 3}) {
          Acc& a = acc[{r, sct, seg}];
          a.n += 1, a.sum += dev.d[i], a.sq += dev.d[i] * dev.d[i];
        }
      }
    }
    char line[160];
    for (const auto& [key, a] : acc) {
      const auto [r, sct, seg] = key;
      if (a.n < 10) continue;
      const double mean = a.sum / a.n, sd = std::sqrt(std::max(0.0, a.sq / a.n - mean * mean));
      stds[{sct, seg}].push_back(sd * 1e3);
      std::snprintf(line, sizeof line, "%d,%s,%s,%.1f,%d,%.4f,%.4f\n", k, r == 0 ? "left" : "right",
                    sct == 3 ? "whole" : sections[sct], seg * args.segment_m, int(a.n), mean * 1e3, sd * 1e3);
      csv += line;
    }
    fs::remove_all(ds);  // the frames: gigabytes over ten runs
    fs::remove(ds + "_map.ply");
  }
  writeText(d + "/railhead_reliability.csv", csv);

  // Summary: the mean of the stds per section (the thesis's table 5.2 beside it).
  const char* names[] = {"left", "centre", "right", "whole"};
  const double thesis[] = {3.12, 2.33, 3.01, 2.81};
  json summary = {{"runs", args.runs}, {"segment_m", args.segment_m}, {"scenario", args.scenario}};
  std::printf("railhead reliability over %d runs (%s): mean std of the deviations from the true railhead per %.0f m segment\n",
              args.runs, args.scenario.c_str(), args.segment_m);
  std::vector<std::vector<double>> curve(4, std::vector<double>(segments, std::nan("")));
  for (int sct : {3, 0, 1, 2}) {
    double sum = 0;
    int n = 0;
    for (int seg = 0; seg < segments; ++seg) {
      const auto it = stds.find({sct, seg});
      if (it == stds.end()) continue;
      double m = 0;
      for (double v : it->second) m += v, sum += v, ++n;
      curve[sct][seg] = m / it->second.size();
    }
    const double mean = n ? sum / n : std::nan("");
    summary[names[sct]] = {{"mean_std_mm", mean}, {"thesis_std_mm", thesis[sct]}};
    std::printf("  %-6s %.3f mm (thesis %.2f mm)\n", names[sct], mean, thesis[sct]);
  }
  writeText(d + "/summary.json", summary.dump(2) + "\n");

  // Plot: std against station per section, averaged over runs and rails.
  const int W = 720, H = 420, L = 70, R = 20, Tp = 30, B = 50;
  cv::Mat img(H, W, CV_8UC3, cv::Scalar(255, 255, 255));
  double ymax = 0.5;
  for (const auto& c : curve)
    for (double v : c)
      if (!std::isnan(v)) ymax = std::max(ymax, 1.2 * v);
  auto px = [&](double x, double y) {
    return cv::Point(int(L + x / (segments * args.segment_m) * (W - L - R)), int(H - B - y / ymax * (H - Tp - B)));
  };
  cv::rectangle(img, px(0, 0), px(segments * args.segment_m, ymax), cv::Scalar(0, 0, 0));
  const cv::Scalar colors[] = {{200, 80, 0}, {0, 150, 0}, {0, 0, 200}, {60, 60, 60}};
  for (int sct = 0; sct < 4; ++sct) {
    for (int seg = 0; seg + 1 < segments; ++seg)
      if (!std::isnan(curve[sct][seg]) && !std::isnan(curve[sct][seg + 1]))
        cv::line(img, px((seg + 0.5) * args.segment_m, curve[sct][seg]), px((seg + 1.5) * args.segment_m, curve[sct][seg + 1]),
                 colors[sct], 2, cv::LINE_AA);
    cv::putText(img, names[sct], {W - R - 90, Tp + 20 + 18 * sct}, cv::FONT_HERSHEY_SIMPLEX, 0.5, colors[sct], 1, cv::LINE_AA);
  }
  char label[64];
  for (int t = 0; t <= 4; ++t) {
    std::snprintf(label, sizeof label, "%.2f", ymax * t / 4);
    cv::putText(img, label, px(0, ymax * t / 4) + cv::Point(-55, 5), cv::FONT_HERSHEY_SIMPLEX, 0.45, {0, 0, 0}, 1, cv::LINE_AA);
  }
  for (int seg = 0; seg <= segments; seg += std::max(1, segments / 10)) {
    std::snprintf(label, sizeof label, "%g", seg * args.segment_m);
    cv::putText(img, label, px(seg * args.segment_m, 0) + cv::Point(-8, 20), cv::FONT_HERSHEY_SIMPLEX, 0.45, {0, 0, 0}, 1, cv::LINE_AA);
  }
  cv::putText(img, "station (m)", {W / 2 - 40, H - 10}, cv::FONT_HERSHEY_SIMPLEX, 0.5, {0, 0, 0}, 1, cv::LINE_AA);
  cv::putText(img, "std of the deviation from the true railhead (mm)", {L, Tp - 10}, cv::FONT_HERSHEY_SIMPLEX, 0.5,
              {0, 0, 0}, 1, cv::LINE_AA);
  if (!cv::imwrite(d + "/railhead_reliability.png", img)) throw std::runtime_error(args.out + ": cannot write the plot");
  out.commit();
  return 0;
}

}  // namespace scanbench

namespace scanbench {

namespace {

/// A height-field mesh as an image seen from above: one pixel per cell (scaled up to at least
/// `min_width` pixels across), its height in a color map over the 2nd to 98th percentile.
cv::Mat heightImage(const TriangleMesh& mesh, double cell_m, int min_width = 900) {
  if (mesh.vertices.empty()) return {};
  float x0 = mesh.vertices[0].x(), y0 = mesh.vertices[0].y(), x1 = x0, y1 = y0;
  std::vector<float> z;
  for (const auto& v : mesh.vertices) {
    x0 = std::min(x0, v.x()), x1 = std::max(x1, v.x()), y0 = std::min(y0, v.y()), y1 = std::max(y1, v.y());
    z.push_back(v.z());
  }
  std::sort(z.begin(), z.end());
  const float z_lo = z[z.size() * 2 / 100], z_hi = std::max(z[z.size() * 98 / 100], z_lo + 1e-6f);
  const int w = int(std::lround((x1 - x0) / cell_m)) + 1, h = int(std::lround((y1 - y0) / cell_m)) + 1;
  cv::Mat gray(h, w, CV_8UC1, cv::Scalar(0)), mask(h, w, CV_8UC1, cv::Scalar(0));
  for (const auto& v : mesh.vertices) {
    // x along the image's width, y (left) upwards.
    const int u = int(std::lround((v.x() - x0) / cell_m)), row = h - 1 - int(std::lround((v.y() - y0) / cell_m));
    gray.at<std::uint8_t>(row, u) = cv::saturate_cast<std::uint8_t>(1 + 254.0 * (v.z() - z_lo) / (z_hi - z_lo));
    mask.at<std::uint8_t>(row, u) = 255;
  }
  cv::Mat color;
  cv::applyColorMap(gray, color, cv::COLORMAP_JET);
  color.setTo(cv::Scalar::all(255), mask == 0);
  const int scale = std::max(1, (min_width + w - 1) / w);
  if (scale > 1) cv::resize(color, color, cv::Size(), scale, scale, cv::INTER_NEAREST);
  return color;
}

}  // namespace

int commandMeshes(const MeshesArgs& args) {
  const Scenario sc = loadScenario(args.scenario, args.sets);
  StagedDirectory out(args.out, "meshes.csv");
  const std::string d = out.path();
  simulateOne(sc, true, d + "/data", "survey");
  const ProcessOutput po = processDataset(d + "/data", sc.pipeline, nullptr, d + "/estimate", d + "/map.ply", "survey");
  const json score = scoreDirectory(d + "/estimate", d + "/data", sc.match_tolerance_m);
  const Eigen::Isometry3d T_world_map = worldFromMap(score);
  const std::vector<MapPoint>& map = po.result.map;
  if (map.empty()) throw InputError(args.scenario + ": the survey's map is empty");
  float x_lo = map[0].position.x(), x_hi = x_lo;
  for (const auto& p : map) x_lo = std::min(x_lo, p.position.x()), x_hi = std::max(x_hi, p.position.x());
  const double mid = 0.5 * (double(x_lo) + double(x_hi));

  // The thesis's 1 mm mesh over 1 m: the frames that see the middle metre integrated again at a
  // 1 mm voxel (a 1 mm map of the whole run would not fit), only their points in that metre.
  const double fine_cell = 0.001, fine_x0 = mid - 0.5, fine_x1 = mid + 0.5;
  VoxelAccumulator fine(fine_cell);
  {
    const TumDatasetReader reader(d + "/data");
    const RigCalibration& calib = reader.calibration();
    std::vector<std::size_t> seen(calib.cameras.size(), 0);  // each camera's frames so far
    Progress progress("mesh 1 mm");
    for (std::size_t i = 0; i < reader.size(); ++i) {
      bool near = false;
      std::vector<std::pair<int, Eigen::Isometry3d>> poses;
      for (const RigMember& m : reader.members(i)) {
        const Eigen::Isometry3d T = po.result.cameras.at(m.camera).at(seen[m.camera]++).T;
        poses.emplace_back(m.camera, T);
        near |= std::abs(T.translation().x() - mid) < 1.5;  // a camera sees at most a metre or so
      }
      if (near) {
        const RigFrame rig = reader.read(i);
        for (std::size_t f = 0; f < rig.frames.size(); ++f) {
          const auto& cam = calib.cameras.at(rig.frames[f].camera);
          OrganizedCloud cloud = makeOrganizedCloud(rig.frames[f].depth_m, cam.intrinsics, sc.pipeline.normals);
          cloud.bgr = toCloudGrid(rig.frames[f].bgr, cam.intrinsics, sc.pipeline.normals);
          fine.integrate(cloud, poses[f].second, 1, {fine_x0, fine_x1});
        }
      }
      progress(i + 1, reader.size());
    }
  }
  struct Spec {
    std::string name;
    double cell, x0, x1;
    const std::vector<MapPoint>* points;
  };
  const std::vector<MapPoint> fine_points = fine.points();
  const std::vector<Spec> specs = {{"500mm", 0.5, -1e300, 1e300, &map},
                                   {"10mm", 0.01, double(x_lo), double(x_lo) + 10.0, &map},
                                   {"1mm", fine_cell, fine_x0, fine_x1, &fine_points}};
  const auto palette = heightFieldPalette();
  std::string csv = "mesh,cell_m,x0_m,x1_m,vertices,triangles,map_points,rms_mm,median_abs_mm,p95_abs_mm,within_20mm\n";
  json meshes = json::array();
  for (const Spec& sp : specs) {
    HeightFieldOptions o;
    o.cell_m = sp.cell, o.x0_m = sp.x0, o.x1_m = sp.x1;
    const TriangleMesh mesh = heightFieldMesh(*sp.points, o);
    writeMeshPly(d + "/mesh_" + sp.name + ".ply", mesh, palette);
    const cv::Mat view = heightImage(mesh, sp.cell);
    if (!cv::imwrite(d + "/mesh_" + sp.name + ".png", view)) throw std::runtime_error(d + "/mesh_" + sp.name + ".png: cannot write");
    // The mesh against the true surface: each vertex along the vertical (a height field's own
    // direction), as the map's points are scored along their normals.
    std::vector<MapPoint> vertices(mesh.vertices.size());
    for (std::size_t k = 0; k < vertices.size(); ++k) {
      vertices[k].position = mesh.vertices[k];
      vertices[k].normal = Eigen::Vector3f::UnitZ();
    }
    const json acc = mapAccuracy(vertices, T_world_map, sc, true);
    double x0 = 1e300, x1 = -1e300;
    for (const auto& v : mesh.vertices) x0 = std::min(x0, double(v.x())), x1 = std::max(x1, double(v.x()));
    char row[320];
    std::snprintf(row, sizeof row, "%s,%g,%.3f,%.3f,%zu,%zu,%zu,%.3f,%.3f,%.3f,%d\n", sp.name.c_str(), sp.cell, x0, x1,
                  mesh.vertices.size(), mesh.triangles.size(), sp.points->size(), acc.value("rms_mm", std::nan("")),
                  acc.value("median_abs_mm", std::nan("")), acc.value("p95_abs_mm", std::nan("")),
                  acc.value("within_20mm", 0));
    csv += row;
    meshes.push_back({{"mesh", sp.name}, {"cell_m", sp.cell}, {"x0_m", x0}, {"x1_m", x1},
                      {"vertices", mesh.vertices.size()}, {"triangles", mesh.triangles.size()},
                      {"ply", "mesh_" + sp.name + ".ply"}, {"png", "mesh_" + sp.name + ".png"}, {"accuracy", acc}});
  }
  writeText(d + "/meshes.csv", csv);
  writeJson(d + "/meshes.json", {{"scenario", args.scenario},
                                 {"sets", args.sets},
                                 {"trajectory", score.at("trajectory")},
                                 {"map", mapAccuracy(map, T_world_map, sc, true)},
                                 {"meshes", meshes}});
  // The frames go; the truth, the estimate and the maps stay.
  for (const auto& e : fs::directory_iterator(d + "/data"))
    if (e.is_directory() && fs::exists(e.path() / "depth.txt")) fs::remove_all(e.path());
  out.commit();
  std::printf("%s", csv.c_str());
  return 0;
}

}  // namespace scanbench
