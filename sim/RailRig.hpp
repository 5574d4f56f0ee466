#pragma once
/// Camera mounts of the rail rig (thesis sec. 4.3: each Kinect 0.6 m from its rail, at 30 deg).
#include <vector>

#include "core/Calibration.hpp"
#include "scenes/World.hpp"

namespace scanbench {

struct RailRigOptions {
  double distance_m = 0.6;   ///< camera centre to the railhead's top centre
  double angle_deg = 30.0;   ///< optical axis from the vertical, tilted from the gauge side
  bool IsValid(std::string* error) const;
};

/// One camera per rail (cam0 left, cam1 right), looking at the railhead top from the gauge side,
/// image x along the direction of travel. Poses are in the cart frame (RailCart).
std::vector<CameraCalibration> railRigCameras(const RailGeometry& track,
                                              const RailRigOptions& options,
                                              const PinholeCamera& intrinsics);

}  // namespace scanbench
