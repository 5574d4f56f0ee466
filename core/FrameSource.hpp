#pragma once
/// The one interface the core reads frames through: a recorded dataset or the simulator.
#include <array>
#include <cstddef>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "core/Calibration.hpp"
#include "core/Frame.hpp"
#include "core/Pose.hpp"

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
  /// Ground-truth poses of camera `camera` where the recording has them; empty otherwise.
  virtual Trajectory groundTruth(int /*camera*/) const { return {}; }
  /// What the frames are read from, for messages.
  virtual std::string describe() const = 0;
};

/// Checks a depth image against its camera's size; throws InputError naming `what`.
void checkDepthSize(const cv::Mat& depth_m, const PinholeCamera& intrinsics, const std::string& what);

/// Gives `frame` (its depth set) its color registered to depth: `color` is the color camera's
/// image when `camera` has a color camera (registered here, as the device software does), else
/// it must be registered already (depth's size). An empty `color` gives mid grey. Throws
/// InputError naming `what` on a size that does not fit.
void attachColor(Frame& frame, const cv::Mat& color, const CameraCalibration& camera, const std::string& what);

/// How to read a recording whose own files do not say everything (a plain TUM RGB-D
/// directory, a ROS bag without this project's calibration topic).
struct SourceOptions {
  double association_tolerance_s = 0.02;   ///< color to depth, by nearest time stamp
  std::string calibration_path;            ///< loadCalibrationFile(): replaces the recording's own
  std::optional<std::array<double, 4>> intrinsics;  ///< fx fy cx cy (pinhole; size from the frames)
  std::optional<double> depth_scale;       ///< 16-bit depth units per metre
};

/// Opens a recording: a dataset directory in this project's layout (calibration.yaml and
/// camN/), a plain TUM RGB-D directory (rgb.txt, depth.txt, groundtruth.txt), a ROS bag, or a
/// directory of bags (one per camera). Throws InputError naming the path when it is none.
std::unique_ptr<FrameSource> openFrameSource(const std::string& path, const SourceOptions& options = {});

}  // namespace scanbench
