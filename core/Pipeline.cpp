#include "core/Pipeline.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <deque>
#include <memory>
#include <optional>
#include <stdexcept>

#include <tbb/parallel_for.h>

#include "core/Error.hpp"

namespace scanbench {

bool PipelineOptions::IsValid(std::string* error) const {
  if (!odometry.IsValid(error) || !localisation.IsValid(error) || !change.IsValid(error) ||
      !lod.IsValid(error) || !peer.IsValid(error) || !graph.IsValid(error))
    return false;
  if (change_method != "thesis" && change_method != "ours") {
    if (error) *error = "change_method must be thesis or ours";
    return false;
  }
  if (!batches.IsValid(error) || !distress_batches.IsValid(error)) return false;
  if (refine_extrinsics && !extrinsics.IsValid(error)) return false;
  if (road_profile && (!road.IsValid(error) || !distress.IsValid(error))) return false;
  if (!(prior_margin_m >= 0 && prior_reach_m >= 0 && prior_window_m >= 0)) {
    if (error) *error = "prior_margin_m, prior_reach_m and prior_window_m must be >= 0";
    return false;
  }
  if (!(map_voxel_m > 0) || integrate_stride_px < 1 || initial_search_m < 0 ||
      !(initial_search_step_m > 0) || !(initial_search_fine_step_m > 0) || min_overlap_ratio < 0 || pose_graph_span < 1 ||
      !(motion_prior_information > 0) || !(odometry_sigma_fraction > 0) ||
      !(odometry_sigma_floor_m > 0) || !(imu_bias_gain >= 0 && imu_bias_gain <= 1) ||
      !(gravity_sigma_floor_mps2 > 0) || !(gyro_noise_density > 0)) {
    if (error) *error = "map_voxel_m > 0, integrate_stride_px >= 1, search step > 0, pose_graph_span >= 1 "
                        "and motion_prior_information, odometry, gravity and gyro sigmas > 0, imu_bias_gain in [0, 1] required";
    return false;
  }
  if (!registration_bias.empty()) {
    for (int gap = 1; gap <= pose_graph_span; ++gap)
      if (!registration_bias.count(gap)) {
        if (error) *error = "registration_bias: no bias for gap " + std::to_string(gap) + " (the pose graph's span is " +
                            std::to_string(pose_graph_span) + ")";
        return false;
      }
    for (const auto& [gap, b] : registration_bias)
      if (gap < 1 || !b.allFinite() || b.head<3>().cwiseAbs().maxCoeff() > 0.01 || b.tail<3>().cwiseAbs().maxCoeff() > 0.01) {
        if (error) *error = "registration_bias: gap " + std::to_string(gap) +
                            ": gaps >= 1 and finite biases within 0.01 rad and 0.01 m required";
        return false;
      }
  }
  return true;
}

void estimateLampShading(const FrameSource& source, RigCalibration& calibration, std::size_t frames,
                         const ProgressCallback& progress) {
  std::vector<LampShading> shading(calibration.cameras.size());
  const std::size_t n = source.size(), take = std::min(n, frames);
  for (std::size_t j = 0; j < take; ++j) {
    const RigFrame rig = source.read(take > 1 ? j * (n - 1) / (take - 1) : 0);
    for (const Frame& f : rig.frames)
      if (!f.bgr.empty()) shading.at(f.camera).add(f.bgr, f.depth_m > 0);
    if (progress) progress(j + 1, take);
  }
  for (std::size_t c = 0; c < shading.size(); ++c) calibration.cameras[c].lamp_shading = shading[c].estimate();
}

RigView makeRigView(const RigFrame& frame, const RigCalibration& calibration,
                    const NormalOptions& normals) {
  RigView view;
  for (const Frame& f : frame.frames) {
    const auto& cam = calibration.cameras.at(f.camera);
    view.intrinsics.push_back(cloudCamera(cam.intrinsics, normals));
    view.T_cart_cam.push_back(cam.T_cart_cam);
    view.cameras.push_back(f.camera);
  }
  // The cameras' clouds side by side (each is its own; their serial parts, the allocations,
  // overlap): the same clouds on any thread count.
  view.clouds.resize(frame.frames.size());
  tbb::parallel_for(std::size_t(0), frame.frames.size(), [&](std::size_t c) {
    const Frame& f = frame.frames[c];
    const PinholeCamera& raw = calibration.cameras.at(f.camera).intrinsics;
    view.clouds[c] = makeOrganizedCloud(f.depth_m, raw, normals);
    view.clouds[c].bgr = toCloudGrid(f.bgr, raw, normals);
    view.clouds[c].lamp_shading = toCloudGrid(calibration.cameras.at(f.camera).lamp_shading, raw, normals);
  });
  return view;
}

namespace {

/// The clouds of the cameras both views have but `skip`, each view's in camera order
/// (registering a rig frame to an older one when their cameras differ: cameras at different
/// frame rates).
std::pair<RigView, RigView> sharedCameras(const RigView& a, const RigView& b, const std::vector<int>& skip) {
  std::pair<RigView, RigView> shared;
  for (std::size_t i = 0; i < a.cameras.size(); ++i)
    for (std::size_t j = 0; j < b.cameras.size(); ++j)
      if (a.cameras[i] == b.cameras[j] && std::find(skip.begin(), skip.end(), a.cameras[i]) == skip.end()) {
        shared.first.append(a, i);
        shared.second.append(b, j);
      }
  return shared;
}

/// The motion `V` of one interval carried over `ratio` times that interval at the same twist
/// (rotation about the same axis, translation in proportion: the motions are small).
Eigen::Isometry3d scaleMotion(const Eigen::Isometry3d& V, double ratio) {
  const Eigen::AngleAxisd aa(V.linear());
  Eigen::Isometry3d S = Eigen::Isometry3d::Identity();
  S.linear() = Eigen::AngleAxisd(aa.angle() * ratio, aa.axis()).toRotationMatrix();
  S.translation() = V.translation() * ratio;
  return S;
}

/// Runs `reg(T_init)` from offsets along the cart's x axis and keeps the best-fitting result
/// (most correspondences weighted by fit, the color term's fit included), then returns it.
/// Where the color term decided the best (the geometry leaves the track direction open, as on
/// a road), the texture's basin is a few millimetres, narrower than the step: the range is
/// searched again at `initial_search_fine_step_m`.
template <typename Register>
RegistrationResult searchAlongTrack(const Eigen::Isometry3d& T_center, const PipelineOptions& o,
                                    Register&& reg) {
  std::optional<RegistrationResult> best;
  double best_score = -1;
  auto search = [&](double step) {
    const int steps = static_cast<int>(std::floor(o.initial_search_m / step));
    for (int k = -steps; k <= steps; ++k) {
      Eigen::Isometry3d T = T_center;
      T.translation() += T_center.linear().col(0) * (k * step);
      RegistrationResult r = reg(T);
      // Inliers count most; a tight residual breaks ties between hypotheses that converge.
      const double score = r.inlier_ratio / (1.0 + (r.rmse_m + r.photometric_rmse_m) / 0.002);
      if (score > best_score) {
        best_score = score;
        best = std::move(r);
      }
    }
  };
  search(o.initial_search_step_m);
  if (best->photometric_correspondences > 0 && o.initial_search_fine_step_m < o.initial_search_step_m)
    search(o.initial_search_fine_step_m);
  return *best;
}

/// A batch's stats into the run's: counts summed, the rest as their mean weighted by the
/// voxels compared (`weight`: theirs so far).
void mergeBatchStats(const LodChangeStats& b, LodChangeStats* t, double* weight) {
  const double w = double(b.compared_new + b.compared_map);
  auto mean = [&](double a, double v) { return w + *weight > 0 ? (a * *weight + v * w) / (*weight + w) : 0.0; };
  t->noise_m = mean(t->noise_m, b.noise_m);
  t->distance_spread_m = mean(t->distance_spread_m, b.distance_spread_m);
  t->median_lod_m = mean(t->median_lod_m, b.median_lod_m);
  t->compared_new += b.compared_new, t->compared_map += b.compared_map;
  t->raised_points += b.raised_points, t->missing_points += b.missing_points;
  t->unbacked += b.unbacked, t->seen_once += b.seen_once, t->unviewed += b.unviewed, t->noise_tails += b.noise_tails;
  *weight += w;
}

/// The same for the thesis detector's: the per-voxel medians weighted by the batch's own points.
void mergeBatchStats(const ChangeDetectorStats& b, double own_points, ChangeDetectorStats* t, double* weight) {
  auto mean = [&](std::uint32_t a, std::uint32_t v) {
    return std::uint32_t(std::lround((a * *weight + v * own_points) / std::max(1.0, *weight + own_points)));
  };
  t->median_observations = mean(t->median_observations, b.median_observations);
  t->min_observations_used = mean(t->min_observations_used, b.min_observations_used);
  t->new_voxel_points += b.new_voxel_points;
  t->changed_points += b.changed_points;
  *weight += own_points;
}

/// Detections in the order the detectors give theirs: by x, then y.
void sortAlongX(std::vector<Detection>* d) {
  std::sort(d->begin(), d->end(), [](const Detection& a, const Detection& b) {
    return a.position.x() != b.position.x() ? a.position.x() < b.position.x() : a.position.y() < b.position.y();
  });
}

/// (x, y) bounds in the map of a view's points placed by `T_map_cart` (every 8th pixel each way).
Eigen::AlignedBox2d viewBox(const RigView& view, const Eigen::Isometry3d& T_map_cart) {
  Eigen::AlignedBox2d box;
  for (std::size_t c = 0; c < view.clouds.size(); ++c) {
    const OrganizedCloud& cloud = view.clouds[c];
    const Eigen::Isometry3d T = T_map_cart * view.T_cart_cam[c];
    for (int v = 0; v < cloud.height; v += 8)
      for (int u = 0; u < cloud.width; u += 8) {
        const int i = cloud.index(u, v);
        if (cloud.valid[i]) box.extend((T * cloud.points[i].cast<double>()).head<2>());
      }
  }
  return box;
}

/// The prior map around the frames, as a k-d-tree map: read anew where a frame's points reach
/// beyond the part read. The parts depend on the poses alone (deterministic), and a query
/// within the needed bounds finds what it would in the whole map.
class PriorWindow {
 public:
  PriorWindow(const PriorMap& prior, double grow_m) : prior_(prior), grow_m_(grow_m) {}
  const PointMap& around(Eigen::AlignedBox2d needed, double reach_m) {
    if (needed.isEmpty()) needed = Eigen::AlignedBox2d(Eigen::Vector2d::Zero(), Eigen::Vector2d::Zero());
    needed.min().array() -= reach_m;
    needed.max().array() += reach_m;
    if (!map_ || !loaded_.contains(needed)) {
      loaded_ = needed;
      loaded_.min().array() -= grow_m_;
      loaded_.max().array() += grow_m_;
      map_.emplace(prior_.region(loaded_));
      ++loads_;
    }
    return *map_;
  }
  std::size_t loads() const { return loads_; }

 private:
  const PriorMap& prior_;
  double grow_m_;
  Eigen::AlignedBox2d loaded_;
  std::optional<PointMap> map_;
  std::size_t loads_ = 0;
};

}  // namespace

RunResult processRun(const FrameSource& source, const PipelineOptions& options,
                     const PriorMap* prior, const ProgressCallback& progress, const MapSink& map_sink,
                     const ChangeSink& change_sink, const PoseGraphSink& graph_sink) {
  std::string error;
  if (!options.IsValid(&error)) throw InputError("pipeline options: " + error);

  RunResult result;
  const bool graph_mode = options.pose_graph;
  // Progress: one pass, or two with the pose graph (registration, then mapping); one more
  // before them where the extrinsics are refined.
  const std::size_t passes = (graph_mode ? 2 : 1) + (options.refine_extrinsics ? 1 : 0);
  const bool shading = options.lamp_shading_frames > 0 && options.odometry.photometric.enabled();
  const std::size_t shading_frames = shading ? std::min(source.size(), options.lamp_shading_frames) : 0;
  const std::size_t total = source.size() * passes + shading_frames;
  std::size_t done_before = 0;  // frames of the passes before this one, for progress
  RigCalibration refined;
  if (options.refine_extrinsics) {
    ExtrinsicCalibrationOptions eo = options.extrinsics;
    eo.use_odometry = options.use_odometry;
    result.extrinsics = calibrateExtrinsics(source, eo, options.normals, options.odometry,
                                            [&](std::size_t k, std::size_t n) {
      if (progress && n > 0) progress(k * source.size() / n, total);
    });
    refined = source.calibration();
    for (std::size_t c = 0; c < refined.cameras.size(); ++c)
      refined.cameras[c].T_cart_cam = result.extrinsics->refinement.cameras.at(c).T_cart_cam;
    done_before = source.size();
  }
  RigCalibration calib = options.refine_extrinsics ? refined : source.calibration();
  if (shading) {
    estimateLampShading(source, calib, options.lamp_shading_frames, [&](std::size_t k, std::size_t) {
      if (progress) progress(done_before + k, total);
    });
    done_before += shading_frames;
  }
  result.cameras.resize(calib.cameras.size());
  VoxelAccumulator map(options.map_voxel_m);

  // The last frames (newest at the back) with their poses: the previous one is the pair's
  // target; with the pose graph, older ones give the skip edges.
  std::deque<std::pair<std::shared_ptr<const RigView>, Eigen::Isometry3d>> window;
  const std::size_t window_size = graph_mode ? static_cast<std::size_t>(options.pose_graph_span) : 1;
  // A registration edge less its gap's systematic error (options.registration_bias), if given.
  const auto debiased = [&](const Eigen::Isometry3d& T_j_i, int gap) {
    const auto it = options.registration_bias.find(gap);
    return it == options.registration_bias.end() ? T_j_i : Eigen::Isometry3d(T_j_i * expTwist(-it->second));
  };
  // Each camera's newest frame: its view, its place there and its rig frame. Where a rig
  // frame's cameras differ from its predecessor's (cameras at different frame rates), each of
  // its cameras is registered to that camera's own newest frame.
  struct CameraFrame {
    std::shared_ptr<const RigView> view;
    std::size_t cloud = 0;
    std::size_t rig = 0;
  };
  std::vector<std::optional<CameraFrame>> newest(calib.cameras.size());
  std::optional<Eigen::Isometry3d> velocity;  // T_prev^-1 * T_current of the last pair
  double velocity_dt = 0.0;                   // ... over this interval
  double registration_ms = 0.0;
  PoseGraph graph;
  const WheelOdometry* odometry = options.use_odometry ? source.odometry() : nullptr;
  const ImuLog* imu = options.use_imu ? source.imu() : nullptr;
  if (imu && imu->t.size() < 2) imu = nullptr;
  double previous_t = 0.0;
  bool anchored = false;  // an absolute (prior map) edge fixes the map frame

  auto register_pair = [&](const RigView& view, const RigView& target, const Eigen::Isometry3d& T_target,
                           const Eigen::Isometry3d& T_init, const IcpOptions& icp) {
    if (options.method == RegistrationMethod::kOurs) return registerToFrame(view, target, T_target, T_init, icp);
    return registerPeer(options.method, view, target, T_target, T_init, options.peer, icp);
  };
  // Each rig frame's clouds into the map; then the tiles out of every camera's reach (behind
  // the cart) are finished, so the open voxels stay those around the cart. A camera the rig
  // frame lacks (cameras at their own rates) keeps the place of its last frame.
  std::vector<std::optional<Eigen::Vector3d>> camera_origin(calib.cameras.size());
  std::vector<Eigen::Vector3d> origins;
  std::size_t streamed = 0;  // points handed to map_sink so far

  std::optional<PriorWindow> prior_window;
  if (prior) prior_window.emplace(*prior, options.prior_window_m);
  // Compared with the prior: the finished map goes to the batches, and from them to the sinks.
  std::optional<MapBatcher> batcher;
  std::vector<ChangeViewpoint> viewpoints;  // every camera frame integrated, for ours's backing test
  double last_noise_m = 0.0;                // the last batch's calibrated s0 (ours)
  double stats_weight = 0.0;                // what the batches' merged stats are weighted by so far
  if (prior && options.detect_changes) {
    auto detect = [&](const MapBatch& b) {
      Eigen::AlignedBox2d box = b.box;
      box.min().array() -= options.prior_margin_m;
      box.max().array() += options.prior_margin_m;
      const PointMap local(prior->region(box));
      if (options.change_method != "ours") {
        ChangeDetectorStats cs;
        std::vector<Detection> found = detectChanges(b.run, local, options.change, &cs);
        mergeBatchStats(cs, double(b.own), &result.change_stats, &stats_weight);
        return found;
      }
      // The cameras that could have seen the batch's points.
      std::vector<ChangeViewpoint> near;
      const double reach = map.reach();
      for (const ChangeViewpoint& vp : viewpoints)
        if (b.box.squaredExteriorDistance(vp.origin.head<2>()) <= reach * reach) near.push_back(vp);
      LodChangeOptions lod = options.lod;
      lod.fallback_noise_m = last_noise_m;
      lod.voxel_m = options.map_voxel_m;
      LodChangeStats st;
      std::vector<Detection> found = detectChangesLod(b.run, local, lod, &st, near);
      mergeBatchStats(st, &result.lod_stats, &stats_weight);
      if (st.noise_m > 0) last_noise_m = st.noise_m;
      return found;
    };
    auto done = [&](const std::vector<MapPoint>& own, const std::vector<Detection>& found) {
      result.map_points += own.size();
      if (map_sink) map_sink(own);
      if (change_sink) change_sink(own, found);
      if (!map_sink && !change_sink) result.map.insert(result.map.end(), own.begin(), own.end());
    };
    batcher.emplace(options.batches, detect, done);
  }
  // A road: the profiles' points and plane as the map comes; the distresses a batch at a time.
  std::optional<RoadProfileBuilder> profile;
  std::optional<MapBatcher> distress;
  double distress_sq = 0.0;  // residual_rms^2 x cells, summed
  if (options.road_profile) {
    profile.emplace(options.road);
    RoadDistressOptions o = options.distress;
    o.cell_m = options.map_voxel_m;
    distress.emplace(options.distress_batches, [&, o](const MapBatch& b) {
      RoadDistressStats ds;
      std::vector<Detection> found = detectRoadDistress(b.run, fitReferencePlane(b.run), o, &ds);
      RoadDistressStats& t = result.distress;
      t.cells += ds.cells, t.sunk_cells += ds.sunk_cells, t.raised_cells += ds.raised_cells;
      distress_sq += ds.residual_rms_m * ds.residual_rms_m * double(ds.cells);
      t.residual_rms_m = t.cells > 0 ? std::sqrt(distress_sq / double(t.cells)) : 0.0;
      return found;
    });
  }
  std::vector<MapPoint> held;  // finished points taken out for the road's analyses, when not streamed
  auto feed = [&](const std::vector<MapPoint>& points) {
    if (profile) profile->add(points);
    if (distress) distress->add(points);
  };

  auto integrate = [&](const RigView& view, const Eigen::Isometry3d& T) {
    for (std::size_t c = 0; c < view.clouds.size(); ++c) {
      const Eigen::Isometry3d T_map_cam = T * view.T_cart_cam[c];
      map.integrate(view.clouds[c], T_map_cam, options.integrate_stride_px);
      camera_origin.at(static_cast<std::size_t>(view.cameras[c])) = T_map_cam.translation();
      if (profile) profile->addCameraPosition(static_cast<std::size_t>(view.cameras[c]), T_map_cam.translation());
      if (batcher) {
        const PinholeCamera& K = view.intrinsics[c];
        ChangeViewpoint vp;
        vp.origin = T_map_cam.translation();
        vp.R_map_cam = T_map_cam.linear();
        vp.tan_half_x = 0.5 * K.width / K.fx;
        vp.tan_half_y = 0.5 * K.height / K.fy;
        viewpoints.push_back(vp);
      }
    }
    origins.clear();
    for (const auto& o : camera_origin)
      if (o) origins.push_back(*o);
    const std::size_t finished = map.finishOutOfReach(origins, options.map_tile_margin_m);
    if (finished > 0 && (batcher || profile || map_sink)) {
      const std::vector<MapPoint> done = map.takeFinished();
      feed(done);
      if (batcher) {
        batcher->add(done);
      } else if (map_sink) {
        streamed += done.size();
        map_sink(done);
      } else {
        held.insert(held.end(), done.begin(), done.end());
      }
    }
    // A batch cell farther than this from every camera lies in no open tile (a tile within the
    // cell's reach is no farther than its diagonal beyond it).
    const double limit = map.reach() + options.map_tile_margin_m + std::sqrt(2.0) * map.tileSize();
    if (batcher) batcher->advance(origins, limit);
    if (distress) distress->advance(origins, limit);
  };

  for (std::size_t i = 0; i < source.size(); ++i) {
    const RigFrame rig = source.read(i);
    for (const Frame& f : rig.frames)
      if (cv::countNonZero(f.depth_m > 0) == 0)
        throw InputError("frame " + std::to_string(i) + " of camera " +
                         calib.cameras[f.camera].name + ": empty depth image (no valid pixel)");
    const auto t0 = std::chrono::steady_clock::now();
    if (rig.frames.empty()) throw InputError(source.describe() + ": rig frame " + std::to_string(i) + " has no frame");
    auto view_ptr = std::make_shared<RigView>(makeRigView(rig, calib, options.normals));
    const RigView& view = *view_ptr;

    FrameRegistration fr;
    fr.index = static_cast<int>(i);
    // On the cart's clock (the first camera's stamp less its clock offset).
    fr.t = rig.frames.front().t - calib.cameras.at(rig.frames.front().camera).clock_offset_s;
    Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
    auto record = [&](const RegistrationResult& r) {
      fr.ok = r.ok;
      fr.failure = r.failure;
      fr.inlier_ratio = r.inlier_ratio;
      fr.rmse_m = r.rmse_m;
      fr.min_information = r.min_information;
      fr.iterations = r.iterations;
      fr.photometric_correspondences = r.photometric_correspondences;
      fr.photometric_rmse_m = r.photometric_rmse_m;
    };
    std::optional<RegistrationResult> pair, map_result;  // this frame's to its predecessor, to the map
    std::size_t pair_to = i > 0 ? i - 1 : 0;             // the rig frame the pair's edge is to
    std::vector<std::pair<int, std::size_t>> pair_from;  // (camera, rig frame) the pair's clouds came from
    std::optional<double> odo_delta;  // wheel distance since the previous frame
    if (odometry && !window.empty()) {
      const auto d0 = odometry->at(previous_t), d1 = odometry->at(fr.t);
      if (d0 && d1) {
        odo_delta = *d1 - *d0;
        result.used_odometry = true;
      }
    }
    if (window.empty()) {
      if (prior) {
        const PointMap& local = prior_window->around(viewBox(view, Eigen::Isometry3d::Identity()),
                                                     options.initial_search_m + options.prior_reach_m);
        RegistrationResult r = searchAlongTrack(
            Eigen::Isometry3d::Identity(), options,
            [&](const Eigen::Isometry3d& Ti) { return registerToMap(view, local, Ti, options.localisation); });
        // Where the map's geometry leaves directions open, the search cannot tell its offsets
        // apart: those directions start where the map does.
        if (r.partial()) {
          RegistrationResult at_origin = registerToMap(view, local, Eigen::Isometry3d::Identity(), options.localisation);
          if (at_origin.partial() || at_origin.ok) r = std::move(at_origin);
        }
        if (r.inlier_ratio < options.min_overlap_ratio)
          throw InputError("frame 0 (t=" + std::to_string(fr.t) +
                           "): no overlap with the prior map (inlier ratio " +
                           std::to_string(r.inlier_ratio) + ")");
        record(r);
        if (r.ok || r.partial()) {
          T = r.T_map_cart;
          map_result = r;
        }
        if (r.partial()) {
          // Partly: the other directions keep the search's start (the map's origin).
          fr.ok = true;
          fr.failure.clear();
          fr.map_open_directions = r.prior_directions;
          ++result.map_partial_frames;
        } else if (!r.ok) {
          fr.failure = "not localised in the prior map: " + r.failure;
        }
      }
    } else {
      const RigView& previous = *window.back().first;
      const Eigen::Isometry3d T_prev = window.back().second;
      // The start: the last pair's motion again (over this interval), its distance along the
      // track from the wheels where they were recorded.
      Eigen::Isometry3d V = velocity ? *velocity : Eigen::Isometry3d::Identity();
      const double dt = fr.t - previous_t;
      // Stamps' rounding and jitter (at most a few milliseconds) are not a different interval; a
      // frame rate that differs between cameras, or a dropped frame, is (10 % or more).
      if (velocity && velocity_dt > 0 && std::abs(dt / velocity_dt - 1.0) > 0.1) V = scaleMotion(V, dt / velocity_dt);
      if (odo_delta) {
        const double n = V.translation().norm();
        V.translation() = n > 1e-6 ? Eigen::Vector3d(V.translation() * (*odo_delta / n))
                                   : Eigen::Vector3d(*odo_delta, 0.0, 0.0);
      }
      // The gyro's rotation over the interval, where the IMU covers it.
      std::optional<Eigen::Matrix3d> R_imu;
      if (imu) R_imu = imu->rotationBetween(previous_t, fr.t, result.gyro_bias);
      if (R_imu) {
        V.linear() = *R_imu;
        result.used_imu = true;
      }
      const Eigen::Isometry3d T_init = orthonormalized(T_prev * V);
      // The pair's clouds: this frame's and its predecessor's when both have the same cameras;
      // else each camera's with that camera's newest frame, which sits in the predecessor's cart
      // frame at its own rig frame's pose (cameras without an earlier frame wait for the next).
      const RigView* src = &view;
      const RigView* tgt = &previous;
      RigView src_own, tgt_own;
      std::string missing;
      if (view.cameras != previous.cameras) {
        pair_to = 0;
        for (std::size_t a = 0; a < view.cameras.size(); ++a) {
          const int c = view.cameras[a];
          const auto& last = newest[c];
          if (!last) {
            missing += (missing.empty() ? "" : ", ") + calib.cameras[c].name;
            continue;
          }
          src_own.append(view, a);
          tgt_own.append(*last->view, last->cloud,
                         T_prev.inverse() * result.cart[last->rig].T * last->view->T_cart_cam[last->cloud]);
          pair_to = std::max(pair_to, last->rig);
          pair_from.emplace_back(c, last->rig);
        }
        src = &src_own;
        tgt = &tgt_own;
      }
      RegistrationResult r;
      if (src->clouds.empty()) {
        // Nothing to register to yet: the motion prior, flagged.
        r.T_map_cart = T_init;
        r.failure = "no earlier frame of " + missing + " to register to: pose from the motion prior";
      } else {
        auto frame_reg = [&](const Eigen::Isometry3d& Ti) { return register_pair(*src, *tgt, T_prev, Ti, options.odometry); };
        // The first pair has no motion prior: search along the track, except for the thesis
        // pipeline, whose feature matching is its own global initial guess.
        r = velocity || odo_delta || options.method == RegistrationMethod::kThesis
                ? frame_reg(T_init)
                : searchAlongTrack(T_init, options, frame_reg);
        if (r.inlier_ratio < options.min_overlap_ratio) {
          // No overlap where the registration ended. Where the frames overlap at the start
          // (within the coarsest level's gate: a start is centimetres off where the cart
          // lurches), the method moved off it or never reached it (a peer diverging): a failed
          // pair, the pose from the motion prior. Where they do not overlap even there, the
          // recording is at fault.
          IcpOptions loose = options.odometry;
          loose.max_correspondence_m.back() = loose.max_correspondence_m.front();
          const RegistrationResult at_start = evaluateToFrame(*src, *tgt, T_prev, T_init, loose);
          const std::string with =
              src == &view ? "frame " + std::to_string(i - 1) : "its cameras' previous frames";
          if (at_start.inlier_ratio < options.min_overlap_ratio)
            throw InputError("frame " + std::to_string(i) + " (t=" + std::to_string(fr.t) +
                             "): no overlap with " + with + " (inlier ratio " +
                             std::to_string(at_start.inlier_ratio) + " at the start, " +
                             std::to_string(r.inlier_ratio) + " where the registration ended)");
          const double left = r.inlier_ratio;
          r = at_start;
          r.ok = false;
          r.degenerate = false;
          r.prior_directions = 0;
          r.T_map_cart = T_init;
          r.failure = "registration ended without overlap with " + with + " (inlier ratio " +
                      std::to_string(left) + "; " + std::to_string(at_start.inlier_ratio) +
                      " at the start): pose from the motion prior";
        }
        pair = r;
      }
      if (prior && pair && r.ok) {
        // Localise in the prior map from the odometry estimate.
        RegistrationResult rm = registerToMap(
            view, prior_window->around(viewBox(view, r.T_map_cart), options.prior_reach_m), r.T_map_cart,
            options.localisation);
        // Moved beyond half the reach the part read allows: again from there, in the part
        // around where it ended (so that no query fell outside what was read).
        if ((rm.T_map_cart.translation() - r.T_map_cart.translation()).norm() > 0.5 * options.prior_reach_m)
          rm = registerToMap(view, prior_window->around(viewBox(view, rm.T_map_cart), options.prior_reach_m),
                             rm.T_map_cart, options.localisation);
        if (rm.ok) {
          map_result = rm;
          r = rm;
        } else if (rm.partial()) {
          // The map's geometry fixes only some directions (a road: height, roll and pitch; the
          // map has no texture for the color term). The frame overlaps the map, so the pair
          // stands: on the 12 m road its pose was closer to the truth than the map's fix in
          // those directions too (inspection ATE 0.19 mm against 0.39 mm).
          fr.map_open_directions = rm.prior_directions;
          ++result.map_partial_frames;
        } else {
          r.ok = false;
          r.failure = "map localisation failed: " + rm.failure;
        }
      }
      record(r);
      if (r.ok) T = r.T_map_cart;  // localised in the map, or the pair
      // Map localisation failed: the pair's; a degenerate pair: partly the geometry's.
      else if (pair && (pair->ok || pair->partial())) T = pair->T_map_cart;
      else T = T_init;             // failed pair: the motion prior
      velocity = orthonormalized(T_prev.inverse() * T);
      velocity_dt = dt;
      // The bias this pair implies: its rotation against the gyro's, over the interval.
      if (R_imu && pair && pair->ok && r.ok && dt > 0) {
        const Eigen::AngleAxisd e(R_imu->transpose() * velocity->linear());
        result.gyro_bias -= options.imu_bias_gain * (e.angle() / dt) * e.axis();
      }
    }

    if (graph_mode) {
      const int k = graph.addPose(T);
      if (map_result) {
        graph.addAbsolute(k, map_result->T_map_cart,
                          bodyInformation(map_result->H, map_result->T_map_cart, map_result->rmse_m));
        anchored |= map_result->ok;  // a partial fix leaves directions open: pose 0 stays fixed
      }
      if (!window.empty()) {
        const Eigen::Isometry3d& T_prev = window.back().second;
        if (pair && pair->ok) {
          // To the newest rig frame the pair's clouds came from (the predecessor, unless the
          // cameras' frame rates differ; then the other cameras' older frames enter at their
          // chained poses).
          const int gap = k - static_cast<int>(pair_to);
          graph.addRelative(k, static_cast<int>(pair_to),
                            debiased(result.cart[pair_to].T.inverse() * pair->T_map_cart, gap),
                            bodyInformation(pair->H, pair->T_map_cart, pair->rmse_m), RelativeSource::registration, gap);
        } else {
          // Keep the graph connected through the motion prior, weakly; a degenerate pair adds
          // the information it has in the directions the geometry does constrain.
          Information6 info = options.motion_prior_information * Information6::Identity();
          if (pair && pair->partial()) info += bodyInformation(pair->H, pair->T_map_cart, pair->rmse_m);
          graph.addRelative(k, k - 1, T_prev.inverse() * T, info, RelativeSource::motion_prior);
        }
        if (odo_delta) {
          // Along the cart's x only: the wheels say nothing of the rest.
          Eigen::Isometry3d Z = Eigen::Isometry3d::Identity();
          Z.translation().x() = *odo_delta;
          const double sigma = options.odometry_sigma_fraction * std::abs(*odo_delta) + options.odometry_sigma_floor_m;
          Information6 info = Information6::Zero();
          info(3, 3) = 1.0 / (sigma * sigma);
          graph.addRelative(k, k - 1, Z, info, RelativeSource::odometry);
          ++result.odometry_edges;
        }
        // Skip edges to older frames of the window, from the chained estimate.
        for (std::size_t back = 2; back <= window.size(); ++back) {
          const RigView& older = *window[window.size() - back].first;
          const Eigen::Isometry3d& T_older = window[window.size() - back].second;
          const std::size_t older_rig = i - back;
          // The texture blurred more the further the edge reaches (see skip_edge_blur_exponent),
          // up to a 16 px blur.
          IcpOptions icp = options.odometry;
          icp.photometric.blur_px =
              std::min(16.0, icp.photometric.blur_px * std::pow(double(back), options.skip_edge_blur_exponent));
          // The cameras the pair registered to this very frame already are not counted again.
          std::vector<int> used;
          for (const auto& [c, rig_of] : pair_from)
            if (rig_of == older_rig) used.push_back(c);
          RegistrationResult rs;
          if (older.cameras == view.cameras && used.empty()) {
            rs = register_pair(view, older, T_older, T, icp);
          } else {
            const auto [a, b] = sharedCameras(view, older, used);
            if (a.clouds.empty()) continue;
            rs = register_pair(a, b, T_older, T, icp);
          }
          if (!rs.ok) {
            ++result.skip_edges_failed;
            continue;
          }
          const int gap = static_cast<int>(back);
          graph.addRelative(k, k - gap, debiased(T_older.inverse() * rs.T_map_cart, gap),
                            bodyInformation(rs.H, rs.T_map_cart, rs.rmse_m), RelativeSource::registration, gap);
          ++result.skip_edges;
        }
      }
    }
    fr.registration_ms =
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    registration_ms += fr.registration_ms;
    if (!fr.ok) ++result.failed_frames;

    result.cart.push_back({fr.t, T});
    for (const Frame& f : rig.frames)
      result.cameras[f.camera].push_back({f.t, T * calib.cameras[f.camera].T_cart_cam});
    if (!graph_mode) integrate(view, T);
    result.frames.push_back(fr);
    for (std::size_t a = 0; a < view.cameras.size(); ++a) newest[view.cameras[a]] = CameraFrame{view_ptr, a, i};
    window.emplace_back(std::move(view_ptr), T);
    previous_t = fr.t;
    if (window.size() > window_size) window.pop_front();
    if (progress) progress(done_before + i + 1, total);
  }
  result.registration_ms_per_frame = registration_ms / std::max<std::size_t>(1, source.size());
  {
    std::vector<double> ms;
    for (std::size_t i = 1; i < result.frames.size(); ++i) ms.push_back(result.frames[i].registration_ms);
    if (!ms.empty()) {
      std::nth_element(ms.begin(), ms.begin() + ms.size() / 2, ms.end());
      result.registration_ms_median = ms[ms.size() / 2];
    }
  }
  if (graph_mode) {
    window.clear();
    newest.clear();
    if (!anchored && graph.size() > 0) graph.fix(0);
    if (const ImuLog* accel = options.use_gravity ? source.imu() : nullptr)
      for (std::size_t k = 1; k + 1 < result.cart.size(); ++k) {
        const double t0 = result.cart[k - 1].t, t1 = result.cart[k].t, t2 = result.cart[k + 1].t;
        const auto m = accel->specificForceAbout(t0, t1, t2);
        if (!m) continue;
        graph.addGravity(static_cast<int>(k - 1), static_cast<int>(k), static_cast<int>(k + 1), t0, t1, t2,
                         m->mean, m->sigma.cwiseMax(options.gravity_sigma_floor_mps2));
        ++result.gravity_edges;
      }
    if (const ImuLog* gyro = options.use_gyro ? source.imu() : nullptr)
      for (std::size_t k = 1; k < result.cart.size(); ++k) {
        const double t0 = result.cart[k - 1].t, t1 = result.cart[k].t;
        if (!(t1 > t0)) continue;
        const auto R = gyro->rotationBetween(t0, t1, result.gyro_bias);
        if (!R) continue;
        graph.addGyro(static_cast<int>(k - 1), static_cast<int>(k), t0, t1, *R,
                      options.gyro_noise_density * std::sqrt(t1 - t0));
        ++result.gyro_edges;
      }
    std::vector<std::size_t> camera_frame(calib.cameras.size(), 0);  // each camera's frames so far
    if (graph_sink) graph_sink(graph);
    result.graph = graph.optimize(options.graph);
    // The optimised poses, then the map from them: a second pass over the frames (streamed).
    for (std::size_t i = 0; i < source.size(); ++i) {
      const Eigen::Isometry3d T = graph.pose(static_cast<int>(i));
      result.cart[i].T = T;
      const RigFrame rig = source.read(i);
      for (const Frame& f : rig.frames) result.cameras[f.camera][camera_frame[f.camera]++].T = T * calib.cameras[f.camera].T_cart_cam;
      integrate(makeRigView(rig, calib, options.normals), T);
      if (progress) progress(done_before + source.size() + i + 1, total);
    }
  }
  result.map_reopened_voxels = map.reopenedVoxels();
  if (prior_window) result.prior_loads = prior_window->loads();
  prior_window.reset();  // localised: the part of the prior read for it goes before the last batch
  {
    std::vector<MapPoint> rest = map.takePoints();
    feed(rest);
    if (batcher) {
      batcher->add(rest);
      rest = {};
      batcher->finish();
      result.detections = batcher->detections();
      sortAlongX(&result.detections);
      result.change_batches = batcher->batches();
      result.change_peak_points = batcher->peakHeldPoints();
      result.change_truncated = batcher->truncated();
      result.change_deferred = batcher->deferredCells();
    } else if (map_sink) {
      map_sink(rest);
      result.map_points = streamed + rest.size();
    } else {
      held.insert(held.end(), rest.begin(), rest.end());
      result.map = std::move(held);
      result.map_points = result.map.size();
    }
  }
  if (distress) {
    distress->finish();
    std::vector<Detection> found = distress->detections();
    sortAlongX(&found);
    result.detections.insert(result.detections.end(), found.begin(), found.end());
    result.distress_batches = distress->batches();
    result.distress_truncated = distress->truncated();
    result.distress_deferred = distress->deferredCells();
  }
  if (profile) {
    std::vector<std::string> names;
    for (const auto& c : calib.cameras) names.push_back(c.name);
    result.profile_points = profile->keptPoints();
    result.profiles = profile->finish(result.cameras, names);
  }
  return result;
}

}  // namespace scanbench
