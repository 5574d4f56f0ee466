#pragma once
/// Depth frames as OpenEXR (float metres): the measured depth and, from the simulator, its
/// ground truth. Channels (all width x height, ZIP compressed):
///   Z         FLOAT  measured depth along the optical axis, m (0 = invalid)
///   valid     HALF   1 where Z holds a measurement, else 0
///   Z_true    FLOAT  depth of the first surface on the pixel's centre ray, m (0 = none)
///   amplitude FLOAT  the return's amplitude (reflectivity x cos(incidence) / range^2, 1/m^2)
///   material  UINT   id of the material hit (world.json's materials; 65535 = none)
///   defect    UINT   the defect hit: its id in truth/defects.json + 1 (0 = none)
/// The last four are written when the frame carries them.
#include <string>
#include <vector>

#include "core/Frame.hpp"

namespace scanbench {

/// The EXR file of a frame's depth channels, in memory.
std::vector<char> encodeDepthExr(const Frame& frame);
/// Reads the Z channel of an EXR depth frame (CV_32FC1 metres); throws InputError naming the
/// file when it is missing, corrupt or has no Z channel.
cv::Mat readDepthExr(const std::string& path);
/// Reads one channel ("Z", "Z_true", "amplitude", "valid" as CV_32FC1; "material", "defect" as
/// CV_16UC1).
cv::Mat readDepthExrChannel(const std::string& path, const std::string& channel);

}  // namespace scanbench
