#pragma once
/// The one interface the core reads frames through: a recorded dataset or the simulator.
#include <Eigen/Core>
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

/// The cart's IMU (`cart/imu.txt`): body rates (rad/s) and specific force (m/s^2) in the
/// cart's axes (x forward, y left, z up) at increasing times on the cart's clock.
struct ImuLog {
  std::vector<double> t;
  std::vector<Eigen::Vector3d> gyro, accel;
  /// The cart's rotation from t0 to t1 (R_world_cart(t0)^T R_world_cart(t1)), the rates less
  /// `gyro_bias` integrated over the samples (linear between them); nullopt outside the record.
  std::optional<Eigen::Matrix3d> rotationBetween(double t0, double t1, const Eigen::Vector3d& gyro_bias) const;
  /// The specific force about t1: its samples in (t0, t2) averaged with the hat weight that
  /// rises from 0 at t0 to 1 at t1 and falls to 0 at t2, the weight under which the mean
  /// velocities over [t0, t1] and [t1, t2] give the mean acceleration exactly
  /// (PoseGraph::addGravity). `sigma` is that mean's std per axis from the samples' weighted
  /// spread about it, as if their noise were white. Nullopt where the record does not cover
  /// [t0, t2], t0 < t1 < t2 fails, or fewer than `min_samples` samples lie inside.
  struct Mean {
    Eigen::Vector3d mean, sigma;
    int samples = 0;
  };
  std::optional<Mean> specificForceAbout(double t0, double t1, double t2, int min_samples = 8) const;
  /// Reads `timestamp gx gy gz ax ay az` rows ('#' comments); throws InputError naming the file
  /// and line on a malformed row or time going backwards.
  static ImuLog read(const std::string& path);
};

/// Cameras' frames this close in time (on the cart's clock) make one rig frame when read.
inline constexpr double kRigToleranceS = 0.02;

/// One camera's frame in a rig frame: the camera and the frame's place in that camera's stream.
struct RigMember {
  int camera = 0;
  std::size_t k = 0;
};
/// Which frames of the cameras' own streams make up each rig frame (members in camera order).
using RigSchedule = std::vector<std::vector<RigMember>>;

/// Groups the cameras' frames into rig frames by time. `stamps[c]` are camera c's depth time
/// stamps on the cart's clock (its own less its clock offset), increasing. The earliest frame
/// not yet taken opens a rig frame; each other camera's next frame joins it when it lies
/// within `tolerance_s` of the opener. Cameras at one frame rate, triggered together or a few
/// milliseconds apart, give one rig frame per tick with every camera in it; cameras at
/// different rates (or triggered further apart) give rig frames that hold some cameras only.
RigSchedule groupRigFrames(const std::vector<std::vector<double>>& stamps, double tolerance_s);

/// Random-access source of rig frames. Reading a frame may touch the disk; callers stream
/// (read, use, drop) so that memory stays bounded on long runs.
class FrameSource {
 public:
  virtual ~FrameSource() = default;
  virtual const RigCalibration& calibration() const = 0;
  /// Number of rig frames.
  virtual std::size_t size() const = 0;
  /// Rig frame `index`; throws InputError naming the file on missing or corrupt data. It holds
  /// the cameras that captured then (every camera, unless their frame rates differ).
  virtual RigFrame read(std::size_t index) const = 0;
  /// The run's wheel odometry, if it has one (on the cart's clock).
  virtual const WheelOdometry* odometry() const { return nullptr; }
  /// The run's IMU, if it has one (on the cart's clock).
  virtual const ImuLog* imu() const { return nullptr; }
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
  double rig_tolerance_s = kRigToleranceS;  ///< cameras' frames into rig frames (groupRigFrames)
  std::string calibration_path;            ///< loadCalibrationFile(): replaces the recording's own
  std::optional<std::array<double, 4>> intrinsics;  ///< fx fy cx cy (pinhole; size from the frames)
  std::optional<double> depth_scale;       ///< 16-bit depth units per metre
};

/// Opens a recording: a dataset directory in this project's layout (calibration.yaml and
/// camN/), a plain TUM RGB-D directory (rgb.txt, depth.txt, groundtruth.txt), a ROS bag, or a
/// directory of bags (one per camera). Throws InputError naming the path when it is none.
std::unique_ptr<FrameSource> openFrameSource(const std::string& path, const SourceOptions& options = {});

}  // namespace scanbench
