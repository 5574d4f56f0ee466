#pragma once
/// The one interface the core reads frames through: a recorded dataset or the simulator.
#include <cstddef>
#include <optional>
#include <string>
#include <vector>

#include "core/Calibration.hpp"
#include "core/Frame.hpp"

namespace scanbench {

/// Wheel odometry of a run (`cart/odometry.txt`): distance travelled at increasing times.
struct WheelOdometry {
  std::vector<double> t;
  std::vector<double> distance_m;
  /// Distance at `time` by linear interpolation; nullopt outside the record.
  std::optional<double> at(double time) const;
  /// Reads `timestamp left_counts right_counts distance_m` rows ('#' comments); throws
  /// InputError naming the file and line on a malformed row or time going backwards.
  static WheelOdometry read(const std::string& path);
};

/// Random-access source of rig frames. Reading a frame may touch the disk; callers stream
/// (read, use, drop) so that memory stays bounded on long runs.
class FrameSource {
 public:
  virtual ~FrameSource() = default;
  virtual const RigCalibration& calibration() const = 0;
  /// Number of rig frames.
  virtual std::size_t size() const = 0;
  /// Rig frame `index`; throws InputError naming the file on missing or corrupt data.
  virtual RigFrame read(std::size_t index) const = 0;
  /// The run's wheel odometry, if it has one (the cart's clock is camera 0's).
  virtual const WheelOdometry* odometry() const { return nullptr; }
};

}  // namespace scanbench
