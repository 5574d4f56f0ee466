#pragma once
/// Calibrations as real rigs store them, read into a RigCalibration: this project's
/// calibration.yaml, a ROS camera_info YAML (camera_calibration_parsers' format, what
/// `camera_calibration` writes), or an iai_kinect2 calibration folder (kinect2_calibration's
/// calib_ir.yaml, calib_color.yaml, calib_pose.yaml, calib_depth.yaml).
#include <string>
#include <vector>

#include "core/Calibration.hpp"

namespace scanbench {

/// A ROS camera's intrinsics from sensor_msgs/CameraInfo's fields: K (row-major 3x3) and D
/// (plumb_bob or rational_polynomial: k1 k2 p1 p2 [k3 ...]; an empty D is a pinhole). Throws
/// InputError naming `where` on a size, model or value it cannot take.
PinholeCamera cameraFromRosCameraInfo(int width, int height, const std::vector<double>& K,
                                      const std::vector<double>& D, const std::string& distortion_model,
                                      const std::string& where);

/// Reads any of the three forms (a directory is an iai_kinect2 folder; a file with `cameras`
/// is calibration.yaml; one with `camera_matrix` is a camera_info YAML). A one-camera form gives
/// one camera named `cam0` at the rig's origin, with the depth scale of calibration.yaml's
/// default (5000) unless the caller sets it. Throws InputError naming the file and field.
///
/// iai_kinect2: the depth camera is calib_ir.yaml's; the color camera (when calib_color.yaml
/// and calib_pose.yaml are there) is calib_color.yaml's at calib_pose.yaml's rotation and
/// translation, which take depth (IR) coordinates to the color camera's in metres, as
/// kinect2_bridge's registration applies them. calib_depth.yaml's depthShift is reported in
/// `depth_shift_mm` (kinect2_bridge has already added it to the depth it publishes).
RigCalibration loadCalibrationFile(const std::string& path, double* depth_shift_mm = nullptr);

}  // namespace scanbench
