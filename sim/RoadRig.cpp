#include "sim/RoadRig.hpp"

namespace scanbench {

bool RoadRigOptions::IsValid(std::string* error) const {
  if (!(height_m >= 0.5 && height_m <= 3.0) || !(spacing_m >= 0 && spacing_m <= 3.0) ||
      !(ahead_m >= -2.0 && ahead_m <= 3.0)) {
    if (error) *error = "road mount: height_m must be in [0.5, 3], spacing_m in [0, 3], ahead_m in [-2, 3]";
    return false;
  }
  return true;
}

std::vector<CameraCalibration> roadRigCameras(const RoadRigOptions& options, const PinholeCamera& intrinsics) {
  std::vector<CameraCalibration> cameras;
  for (int k = 0; k < 2; ++k) {
    CameraCalibration c;
    c.name = "cam" + std::to_string(k);
    c.intrinsics = intrinsics;
    c.T_cart_cam.linear().col(0) = Eigen::Vector3d::UnitX();    // image x: forward
    c.T_cart_cam.linear().col(1) = -Eigen::Vector3d::UnitY();   // image y: to the right
    c.T_cart_cam.linear().col(2) = -Eigen::Vector3d::UnitZ();   // optical axis: down
    c.T_cart_cam.translation() = Eigen::Vector3d(options.ahead_m, (k == 0 ? 0.5 : -0.5) * options.spacing_m,
                                                 options.height_m);
    cameras.push_back(c);
  }
  return cameras;
}

}  // namespace scanbench
