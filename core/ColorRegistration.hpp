#pragma once
/// Registration of a unit's color image to its depth image, as the device software does
/// (libfreenect2's Registration::apply, the Kinect SDK's coordinate mapper): each depth pixel's
/// point is moved into the color camera and takes the color it projects to, unless a nearer
/// depth pixel hides it there.
#include <opencv2/core.hpp>

#include "core/Calibration.hpp"

namespace scanbench {

struct ColorRegistrationOptions {
  /// A depth pixel is hidden from the color camera by a nearer one landing in the same
  /// z-buffer cell (cell_px color pixels square) by more than max(min_gap_m, rel_gap * z).
  int cell_px = 4;
  double min_gap_m = 0.01;
  double rel_gap = 0.01;
};

/// Color at depth resolution (CV_8UC3, black where the color camera does not see the point).
/// `depth_m` is CV_32FC1 metres in the raw depth image of `depth_camera`.
cv::Mat registerColorToDepth(const cv::Mat& depth_m, const PinholeCamera& depth_camera,
                             const cv::Mat& color_bgr, const ColorCameraCalibration& color,
                             const ColorRegistrationOptions& options = {});

}  // namespace scanbench
