#pragma once
/// A depth+color frame of one camera, and a rig frame (all cameras at one tick).
#include <opencv2/core.hpp>
#include <vector>

namespace scanbench {

/// One camera's frame. Depth in metres (CV_32FC1, 0 = invalid) in the raw depth image.
struct Frame {
  double t = 0.0;  ///< time stamp of the depth frame, this camera's clock, seconds
  int camera = 0;
  cv::Mat depth_m;
  /// Color registered to depth (CV_8UC3 BGR, depth's size), as a FrameSource delivers it.
  cv::Mat bgr;
  /// The color camera's own image and time stamp, as captured (empty when registered only).
  cv::Mat color;
  double t_color = 0.0;
  /// Simulation only, for the EXR ground truth: the depth of the first surface along each
  /// pixel's centre ray (CV_32FC1, 0 = none), the return amplitude (CV_32FC1, 1/m^2 at unit
  /// reflectivity), the material id of the surface hit (CV_16UC1, 65535 = none) and the
  /// defect hit (CV_16UC1: the id in truth/defects.json + 1; 0 = none).
  cv::Mat depth_true_m;
  cv::Mat amplitude;
  cv::Mat material;
  cv::Mat defect;
};

/// The frames of all cameras of the rig taken at one tick.
struct RigFrame {
  int index = 0;
  std::vector<Frame> frames;  ///< one per camera, in camera order
};

}  // namespace scanbench
