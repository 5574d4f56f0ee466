#include "core/FrameSource.hpp"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>

#include "core/ColorRegistration.hpp"
#include "core/Error.hpp"
#include "core/Rosbag.hpp"
#include "core/TumDataset.hpp"

namespace fs = std::filesystem;

namespace scanbench {

namespace {
std::string size(int w, int h) { return std::to_string(w) + "x" + std::to_string(h); }
}  // namespace

std::optional<Eigen::Matrix3d> ImuLog::rotationBetween(double t0, double t1, const Eigen::Vector3d& bias) const {
  if (t.size() < 2 || t0 < t.front() || t1 > t.back() || t1 < t0) return std::nullopt;
  const auto rate = [&](std::size_t j, double at) {  // linear between samples j and j + 1
    const double a = (at - t[j]) / (t[j + 1] - t[j]);
    return Eigen::Vector3d((1 - a) * gyro[j] + a * gyro[j + 1] - bias);
  };
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();
  std::size_t j = static_cast<std::size_t>(std::upper_bound(t.begin(), t.end(), t0) - t.begin());
  j = j == 0 ? 0 : j - 1;
  for (double from = t0; from < t1 && j + 1 < t.size(); ++j) {
    const double to = std::min(t1, t[j + 1]);
    if (to > from) {
      // The mean rate over the piece (trapezoid), one rotation step about it.
      const Eigen::Vector3d w = 0.5 * (rate(j, from) + rate(j, to)) * (to - from);
      const double angle = w.norm();
      if (angle > 0) R = R * Eigen::AngleAxisd(angle, w / angle).toRotationMatrix();
    }
    from = to;
  }
  return R;
}

std::optional<ImuLog::Mean> ImuLog::specificForceAbout(double t0, double t1, double t2, int min_samples) const {
  if (t.size() < 2 || !(t0 < t1 && t1 < t2) || t0 < t.front() || t2 > t.back()) return std::nullopt;
  const auto begin = static_cast<std::size_t>(std::upper_bound(t.begin(), t.end(), t0) - t.begin());
  const auto end = static_cast<std::size_t>(std::lower_bound(t.begin(), t.end(), t2) - t.begin());
  if (end < begin + static_cast<std::size_t>(std::max(1, min_samples))) return std::nullopt;
  const auto weight = [&](double at) { return at <= t1 ? (at - t0) / (t1 - t0) : (t2 - at) / (t2 - t1); };
  double sw = 0, sw2 = 0;
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  for (std::size_t j = begin; j < end; ++j) {
    const double w = weight(t[j]);
    sw += w, sw2 += w * w, sum += w * accel[j];
  }
  Mean m;
  m.mean = sum / sw;
  Eigen::Vector3d spread = Eigen::Vector3d::Zero();
  for (std::size_t j = begin; j < end; ++j) spread += weight(t[j]) * (accel[j] - m.mean).cwiseAbs2();
  // Weighted variance of a sample, then of the weighted mean of independent samples.
  m.sigma = (spread / sw * (sw2 / (sw * sw))).cwiseSqrt();
  m.samples = static_cast<int>(end - begin);
  return m;
}

RigSchedule groupRigFrames(const std::vector<std::vector<double>>& stamps, double tolerance_s) {
  RigSchedule rigs;
  std::vector<std::size_t> next(stamps.size(), 0);
  for (;;) {
    // The earliest frame not yet taken opens the rig frame (ties: the lower camera).
    int opener = -1;
    for (std::size_t c = 0; c < stamps.size(); ++c)
      if (next[c] < stamps[c].size() && (opener < 0 || stamps[c][next[c]] < stamps[opener][next[opener]]))
        opener = static_cast<int>(c);
    if (opener < 0) return rigs;
    const double t0 = stamps[opener][next[opener]];
    std::vector<RigMember> members;
    for (std::size_t c = 0; c < stamps.size(); ++c)
      if (next[c] < stamps[c].size() && stamps[c][next[c]] <= t0 + tolerance_s)
        members.push_back({static_cast<int>(c), next[c]++});
    rigs.push_back(std::move(members));
  }
}

void checkDepthSize(const cv::Mat& depth_m, const PinholeCamera& k, const std::string& what) {
  if (depth_m.cols != k.width || depth_m.rows != k.height)
    throw InputError(what + ": depth image is " + size(depth_m.cols, depth_m.rows) + ", calibration says " +
                     size(k.width, k.height));
}

void attachColor(Frame& frame, const cv::Mat& color, const CameraCalibration& camera, const std::string& what) {
  if (color.empty()) {
    frame.bgr = cv::Mat(frame.depth_m.size(), CV_8UC3, cv::Scalar(128, 128, 128));
    return;
  }
  if (const auto& cc = camera.color) {
    if (color.cols != cc->intrinsics.width || color.rows != cc->intrinsics.height)
      throw InputError(what + ": color image is " + size(color.cols, color.rows) + ", calibration says " +
                       size(cc->intrinsics.width, cc->intrinsics.height));
    frame.bgr = registerColorToDepth(frame.depth_m, camera.intrinsics, color, *cc);
  } else {
    if (color.size() != frame.depth_m.size())
      throw InputError(what + ": color image is " + size(color.cols, color.rows) + ", depth image " +
                       size(frame.depth_m.cols, frame.depth_m.rows) +
                       " (and the calibration has no color camera to register it with)");
    frame.bgr = color;
  }
}

std::unique_ptr<FrameSource> openFrameSource(const std::string& path, const SourceOptions& options) {
  if (fs::is_regular_file(path)) {
    if (fs::path(path).extension() == ".bag") return std::make_unique<RosbagReader>(std::vector<std::string>{path}, options);
    throw InputError(path + ": not a recording (expected a dataset directory or a ROS bag, *.bag)");
  }
  if (!fs::is_directory(path)) throw InputError(path + ": no such dataset directory or bag");
  const bool own_layout = fs::exists(path + "/calibration.yaml") && !fs::exists(path + "/depth.txt");
  bool has_depth_index = fs::exists(path + "/depth.txt");
  if (own_layout)
    for (const auto& cam : readCalibration(path + "/calibration.yaml").cameras)
      has_depth_index = has_depth_index || fs::exists(path + "/" + cam.name + "/depth.txt");
  if (has_depth_index) return std::make_unique<TumDatasetReader>(path, options);
  const std::vector<std::string> bags = bagFiles(path);
  if (!bags.empty()) return std::make_unique<RosbagReader>(bags, options);
  throw InputError(path + ": not a recording (no depth.txt, no camN/depth.txt named by calibration.yaml, no *.bag)");
}

}  // namespace scanbench
