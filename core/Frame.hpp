#pragma once
/// A depth+color frame of one camera, and a rig frame (all cameras at one tick).
#include <opencv2/core.hpp>
#include <vector>

namespace scanbench {

/// One camera's frame. Depth in metres (CV_32FC1, 0 = invalid), color CV_8UC3 (BGR, as OpenCV)
/// registered to depth (same size).
struct Frame {
  double t = 0.0;  ///< time stamp of this camera's clock, seconds
  int camera = 0;
  cv::Mat depth_m;
  cv::Mat bgr;
};

/// The frames of all cameras of the rig taken at one tick.
struct RigFrame {
  int index = 0;
  std::vector<Frame> frames;  ///< one per camera, in camera order
};

}  // namespace scanbench
