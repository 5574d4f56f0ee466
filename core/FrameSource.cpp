#include "core/FrameSource.hpp"

#include <filesystem>

#include "core/ColorRegistration.hpp"
#include "core/Error.hpp"
#include "core/Rosbag.hpp"
#include "core/TumDataset.hpp"

namespace fs = std::filesystem;

namespace scanbench {

namespace {
std::string size(int w, int h) { return std::to_string(w) + "x" + std::to_string(h); }
}  // namespace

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
