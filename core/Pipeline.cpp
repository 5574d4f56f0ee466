#include "core/Pipeline.hpp"

#include <chrono>
#include <cmath>
#include <limits>
#include <optional>

#include "core/Error.hpp"

namespace scanbench {

bool PipelineOptions::IsValid(std::string* error) const {
  if (!odometry.IsValid(error) || !localisation.IsValid(error) || !change.IsValid(error))
    return false;
  if (!(map_voxel_m > 0) || integrate_stride_px < 1 || initial_search_m < 0 ||
      !(initial_search_step_m > 0) || min_overlap_ratio < 0) {
    if (error) *error = "map_voxel_m > 0, integrate_stride_px >= 1, search step > 0 required";
    return false;
  }
  return true;
}

RigView makeRigView(const RigFrame& frame, const RigCalibration& calibration,
                    const NormalOptions& normals) {
  RigView view;
  for (const Frame& f : frame.frames) {
    const auto& cam = calibration.cameras.at(f.camera);
    view.clouds.push_back(makeOrganizedCloud(f.depth_m, cam.intrinsics, normals));
    view.clouds.back().bgr = f.bgr;
    view.intrinsics.push_back(cam.intrinsics);
    view.T_cart_cam.push_back(cam.T_cart_cam);
  }
  return view;
}

namespace {

/// Runs `reg(T_init)` from offsets along the cart's x axis and keeps the best-fitting result
/// (most correspondences weighted by fit), then returns it.
template <typename Register>
RegistrationResult searchAlongTrack(const Eigen::Isometry3d& T_center, const PipelineOptions& o,
                                    Register&& reg) {
  std::optional<RegistrationResult> best;
  double best_score = -1;
  const int steps = static_cast<int>(std::floor(o.initial_search_m / o.initial_search_step_m));
  for (int k = -steps; k <= steps; ++k) {
    Eigen::Isometry3d T = T_center;
    T.translation() += T_center.linear().col(0) * (k * o.initial_search_step_m);
    RegistrationResult r = reg(T);
    // Inliers count most; a tight residual breaks ties between hypotheses that converge.
    const double score = r.inlier_ratio / (1.0 + r.rmse_m / 0.002);
    if (score > best_score) {
      best_score = score;
      best = std::move(r);
    }
  }
  return *best;
}

}  // namespace

RunResult processRun(const FrameSource& source, const PipelineOptions& options,
                     const PointMap* prior, const ProgressCallback& progress) {
  std::string error;
  if (!options.IsValid(&error)) throw InputError("pipeline options: " + error);
  const RigCalibration& calib = source.calibration();
  RunResult result;
  result.cameras.resize(calib.cameras.size());
  VoxelAccumulator map(options.map_voxel_m);

  std::optional<RigView> previous;
  Eigen::Isometry3d T_prev = Eigen::Isometry3d::Identity();
  std::optional<Eigen::Isometry3d> velocity;  // T_prev^-1 * T_current of the last pair
  double registration_ms = 0.0;

  for (std::size_t i = 0; i < source.size(); ++i) {
    const RigFrame rig = source.read(i);
    for (const Frame& f : rig.frames)
      if (cv::countNonZero(f.depth_m > 0) == 0)
        throw InputError("frame " + std::to_string(i) + " of camera " +
                         calib.cameras[f.camera].name + ": empty depth image (no valid pixel)");
    const auto t0 = std::chrono::steady_clock::now();
    RigView view = makeRigView(rig, calib, options.normals);

    FrameRegistration fr;
    fr.index = static_cast<int>(i);
    fr.t = rig.frames.front().t;
    Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
    auto record = [&](const RegistrationResult& r) {
      fr.ok = r.ok;
      fr.failure = r.failure;
      fr.inlier_ratio = r.inlier_ratio;
      fr.rmse_m = r.rmse_m;
      fr.min_information = r.min_information;
    };
    if (!previous) {
      if (prior) {
        const RegistrationResult r = searchAlongTrack(
            Eigen::Isometry3d::Identity(), options,
            [&](const Eigen::Isometry3d& Ti) { return registerToMap(view, *prior, Ti, options.localisation); });
        if (r.inlier_ratio < options.min_overlap_ratio)
          throw InputError("frame 0 (t=" + std::to_string(fr.t) +
                           "): no overlap with the prior map (inlier ratio " +
                           std::to_string(r.inlier_ratio) + ")");
        record(r);
        if (r.ok) T = r.T_map_cart;
        else fr.failure = "not localised in the prior map: " + r.failure;
      }
    } else {
      const Eigen::Isometry3d T_init = orthonormalized(velocity ? T_prev * *velocity : T_prev);
      auto frame_reg = [&](const Eigen::Isometry3d& Ti) {
        return registerToFrame(view, *previous, T_prev, Ti, options.odometry);
      };
      RegistrationResult r = velocity ? frame_reg(T_init) : searchAlongTrack(T_init, options, frame_reg);
      if (r.inlier_ratio < options.min_overlap_ratio)
        throw InputError("frame " + std::to_string(i) + " (t=" + std::to_string(fr.t) +
                         "): no overlap with frame " + std::to_string(i - 1) + " (inlier ratio " +
                         std::to_string(r.inlier_ratio) + ")");
      if (prior && r.ok) {
        // Localise in the prior map from the odometry estimate.
        const RegistrationResult rm = registerToMap(view, *prior, r.T_map_cart, options.localisation);
        if (rm.ok) {
          r = rm;
        } else {
          r.ok = false;
          r.failure = "map localisation failed: " + rm.failure;
        }
      }
      record(r);
      T = r.ok ? r.T_map_cart : T_init;  // a failed pair falls back to the motion prior
      velocity = orthonormalized(T_prev.inverse() * T);
    }
    registration_ms +=
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    if (!fr.ok) ++result.failed_frames;

    result.cart.push_back({fr.t, T});
    for (std::size_t c = 0; c < rig.frames.size(); ++c) {
      const Eigen::Isometry3d T_map_cam = T * calib.cameras[c].T_cart_cam;
      result.cameras[c].push_back({rig.frames[c].t, T_map_cam});
      map.integrate(view.clouds[c], T_map_cam, options.integrate_stride_px);
    }
    result.frames.push_back(fr);
    T_prev = T;
    previous = std::move(view);
    if (progress) progress(i + 1, source.size());
  }
  result.registration_ms_per_frame = registration_ms / std::max<std::size_t>(1, source.size());
  result.map = map.points();
  if (prior) result.detections = detectChanges(result.map, *prior, options.change, &result.change_stats);
  return result;
}

}  // namespace scanbench
