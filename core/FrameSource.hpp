#pragma once
/// The one interface the core reads frames through: a recorded dataset or the simulator.
#include <cstddef>

#include "core/Calibration.hpp"
#include "core/Frame.hpp"

namespace scanbench {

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
};

}  // namespace scanbench
