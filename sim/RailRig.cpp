#include "sim/RailRig.hpp"

#include <cmath>

namespace scanbench {

bool RailRigOptions::IsValid(std::string* error) const {
  if (!(distance_m >= 0.3 && distance_m <= 4.5) || !(angle_deg >= 0 && angle_deg <= 80)) {
    if (error) *error = "mount distance_m must be in [0.3, 4.5] and angle_deg in [0, 80]";
    return false;
  }
  return true;
}

std::vector<CameraCalibration> railRigCameras(const RailGeometry& track,
                                              const RailRigOptions& options,
                                              const PinholeCamera& intrinsics) {
  std::vector<CameraCalibration> cameras;
  const double a = options.angle_deg * M_PI / 180;
  for (int r = 0; r < 2; ++r) {
    const bool per_rail = options.layout == RailRigLayout::kPerRail;
    const double y = track.rail_center_y_m[per_rail ? r : 0];
    // Unit vector across the track from the rail towards the side the camera stands on.
    const double towards_centre = y > 0 ? -1.0 : 1.0;
    const double side = per_rail || r == 1 ? towards_centre : -towards_centre;
    const Eigen::Vector3d target(0, y, 0);  // railhead top, cart frame
    const Eigen::Vector3d up(0, side * std::sin(a), std::cos(a));
    const Eigen::Vector3d z = -up;
    const Eigen::Vector3d x = Eigen::Vector3d::UnitX();
    const Eigen::Vector3d yv = z.cross(x);
    CameraCalibration c;
    c.name = "cam" + std::to_string(r);
    c.intrinsics = intrinsics;
    c.T_cart_cam.linear().col(0) = x;
    c.T_cart_cam.linear().col(1) = yv;
    c.T_cart_cam.linear().col(2) = z;
    c.T_cart_cam.translation() = target + options.distance_m * up;
    cameras.push_back(c);
  }
  return cameras;
}

}  // namespace scanbench
