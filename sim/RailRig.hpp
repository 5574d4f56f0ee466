#pragma once
/// Camera mounts of the rail rig (thesis sec. 4.3: each Kinect 0.6 m from its rail, at 30 deg).
#include <vector>

#include "core/Calibration.hpp"
#include "scenes/World.hpp"

namespace scanbench {

/// Where the two cameras look. `per_rail`: cam0 at the left rail, cam1 at the right, both from
/// the gauge side (the field side of each rail is hidden behind its head). `both_sides`: both
/// at the left rail, cam0 from the field side and cam1 from the gauge side (thesis fig. 4.11
/// read as "0.6 m from the left and right side of the rail"), overlapping on the railhead.
enum class RailRigLayout { kPerRail, kBothSides };

struct RailRigOptions {
  double distance_m = 0.6;   ///< camera centre to the railhead's top centre
  double angle_deg = 30.0;   ///< optical axis from the vertical
  RailRigLayout layout = RailRigLayout::kPerRail;
  bool IsValid(std::string* error) const;
};

/// The two cameras of `options.layout`, each looking at a railhead's top centre, image x along
/// the direction of travel. Poses are in the cart frame (RailCart).
std::vector<CameraCalibration> railRigCameras(const RailGeometry& track,
                                              const RailRigOptions& options,
                                              const PinholeCamera& intrinsics);

}  // namespace scanbench
