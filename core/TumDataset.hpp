#pragma once
/// TUM RGB-D compatible dataset directories (shared/DESIGN.md "Files"): reader and writer.
#include <fstream>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "core/FrameSource.hpp"
#include "core/Pose.hpp"

namespace scanbench {

/// Reads `calibration.yaml` and `camN/{depth,rgb}.txt`; color is associated to depth by the
/// nearest time stamp within `association_tolerance_s`, and registered to depth when the
/// calibration has the camera's color camera (else it must be registered already). Depth files
/// are 16-bit PNG (x depth_scale) or EXR (float metres). Rig frame i is the i-th depth frame of
/// every camera.
class TumDatasetReader : public FrameSource {
 public:
  explicit TumDatasetReader(std::string directory, double association_tolerance_s = 0.02);
  const RigCalibration& calibration() const override { return calibration_; }
  std::size_t size() const override { return size_; }
  RigFrame read(std::size_t index) const override;
  const std::string& directory() const { return directory_; }
  /// Ground-truth camera poses of camera `camera` (`camN/groundtruth.txt`), empty if absent.
  Trajectory groundTruth(int camera) const;
  /// `cart/odometry.txt` when the dataset has it.
  const WheelOdometry* odometry() const override { return odometry_ ? &*odometry_ : nullptr; }

 private:
  struct Entry {
    double t;
    std::string path;
  };
  struct CameraFiles {
    std::vector<Entry> depth;
    std::vector<std::optional<std::string>> rgb;  // associated to each depth entry
  };
  std::string directory_;
  RigCalibration calibration_;
  std::vector<CameraFiles> cameras_;
  std::size_t size_ = 0;
  std::optional<WheelOdometry> odometry_;
};

struct DatasetWriteOptions {
  /// Color camera images (Frame::color) as `jpg` (what a Kinect v2 delivers: it compresses
  /// color on the device) or `png`. Color registered to depth (Frame::bgr) is always PNG.
  std::string color_format = "jpg";
  int jpeg_quality = 90;
  /// Also each depth frame as EXR (`camN/exr/STAMP.exr`, see core/DepthExr.hpp) with its
  /// ground-truth channels when the frame carries them.
  bool exr = false;
};

/// Writes a dataset frame by frame; `finish()` closes the index files. Depth is written as
/// 16-bit PNG (metres x depth_scale), color as the options say.
class TumDatasetWriter {
 public:
  TumDatasetWriter(std::string directory, RigCalibration calibration, DatasetWriteOptions options = {});
  ~TumDatasetWriter();
  /// Writes one rig frame. `T_world_cam`, if given, is each camera's true pose (sim only).
  void write(const RigFrame& frame, const std::vector<Eigen::Isometry3d>* T_world_cam = nullptr);
  void finish();
  /// Bytes of image data written so far.
  std::size_t bytesWritten() const { return bytes_; }

 private:
  std::string directory_;
  RigCalibration calibration_;
  DatasetWriteOptions options_;
  struct CameraStreams;
  std::vector<std::unique_ptr<CameraStreams>> streams_;
  std::size_t bytes_ = 0;
  bool finished_ = false;
};

/// Time stamp as used in file names and index files ("%.6f").
std::string formatTimestamp(double t);

}  // namespace scanbench
