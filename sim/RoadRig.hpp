#pragma once
/// Camera mounts of the road rig (thesis sec. 6.1.1): two cameras in the top left and right
/// halves of the trailer's enclosure, looking straight down, each over a wheel path.
#include <vector>

#include "core/Calibration.hpp"

namespace scanbench {

struct RoadRigOptions {
  double height_m = 0.75;   ///< optical centre above the road (cart frame origin)
  double spacing_m = 1.8;   ///< between the two cameras across the road (the wheel paths)
  double ahead_m = 0.8;     ///< ahead of the trailer's axle (the tyres stay out of view)
  bool IsValid(std::string* error) const;
};

/// cam0 over the left wheel path, cam1 over the right; image x along the direction of travel,
/// image y to the right. Poses in the cart frame (RoadTrailer).
std::vector<CameraCalibration> roadRigCameras(const RoadRigOptions& options, const PinholeCamera& intrinsics);

}  // namespace scanbench
