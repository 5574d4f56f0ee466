#pragma once
/// Rig calibration: per camera intrinsics, extrinsics to the cart, clock offset; depth scale.
/// Stored as `calibration.yaml` in OpenCV FileStorage YAML, readable by any YAML parser.
#include <Eigen/Geometry>
#include <opencv2/core.hpp>
#include <optional>
#include <string>
#include <vector>

#include "core/CameraModel.hpp"

namespace scanbench {

/// A unit's color camera, seen from its depth camera.
struct ColorCameraCalibration {
  PinholeCamera intrinsics;
  Eigen::Isometry3d T_depth_color = Eigen::Isometry3d::Identity();  ///< color optical frame in depth's
};

struct CameraCalibration {
  std::string name = "cam0";
  PinholeCamera intrinsics;                     ///< the depth camera's
  std::optional<ColorCameraCalibration> color;  ///< absent: color images are registered to depth
  Eigen::Isometry3d T_cart_cam = Eigen::Isometry3d::Identity();
  double clock_offset_s = 0.0;  ///< camera clock minus cart clock
  /// The lamps' shading of the color registered to depth (CV_32FC1 log intensity on the depth
  /// grid, see estimateLampShading), taken off the color before the color term's texture is
  /// made. Estimated from the run, not stored in calibration.yaml; empty: none.
  cv::Mat lamp_shading;
};

struct RigCalibration {
  std::vector<CameraCalibration> cameras;
  double depth_scale = 5000.0;  ///< depth PNG units per metre (TUM: 5000)
};

/// Writes calibration.yaml atomically.
void writeCalibration(const std::string& path, const RigCalibration& calibration);
/// Reads calibration.yaml; throws InputError naming the file and field when malformed.
RigCalibration readCalibration(const std::string& path);
/// calibration.yaml's text, and back (`where` names the source in errors): how a ROS bag
/// carries the rig's calibration.
std::string formatCalibration(const RigCalibration& calibration);
RigCalibration parseCalibration(const std::string& text, const std::string& where);

}  // namespace scanbench
