#pragma once
/// A live Kinect v2 through libfreenect2, recorded as a dataset (this project's TUM layout), so
/// that `scanbench process` runs on it as on a simulated run. Built only where libfreenect2 is
/// installed (CMake option SCANBENCH_WITH_FREENECT2; it is not a Debian 12 package).
#include <cstddef>
#include <string>

namespace scanbench {

struct RecordOptions {
  std::string out;              ///< dataset directory (written under a staging name, renamed at the end)
  std::string serial;           ///< device serial; empty: the first device found
  std::string pipeline = "cpu"; ///< libfreenect2's depth decoding: cpu | opengl | opencl | cuda
  double fps = 30.0;            ///< keep at most this many frames per second (the device runs at 30)
  std::size_t max_frames = 0;   ///< stop after this many frames (0: until --seconds or Ctrl-C)
  double max_seconds = 0.0;     ///< stop after this long (0: no limit)
  double depth_scale = 5000.0;  ///< 16-bit depth PNG units per metre
};

/// True when this build has libfreenect2.
bool haveFreenect2();

/// Records until a limit or SIGINT: per frame the depth undistorted by the device's own IR
/// intrinsics (libfreenect2::Registration) and the color registered to it, stamped with the
/// host's clock when the frame arrived (seconds since the epoch). calibration.yaml holds the IR
/// intrinsics (no distortion: the frames are undistorted); device.json the unit's serial,
/// firmware and factory parameters. Throws InputError when no device opens. Returns frames.
std::size_t recordFreenect2(const RecordOptions& options);

}  // namespace scanbench
