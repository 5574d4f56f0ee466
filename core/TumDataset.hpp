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

/// Reads a dataset directory in one of two layouts:
/// - this project's: `calibration.yaml` and `camN/{depth,rgb,groundtruth}.txt` per camera;
/// - a plain TUM RGB-D recording (Sturm et al. 2012): `depth.txt`, `rgb.txt` and optionally
///   `groundtruth.txt` at the top, one camera, no calibration file: the intrinsics come from
///   `SourceOptions::calibration_path` or `::intrinsics`, the depth scale from
///   `::depth_scale` (TUM's 5000 by default).
/// Color is associated to depth by the nearest time stamp within the tolerance, and registered
/// to depth when the calibration has the camera's color camera (else it must be registered
/// already). Depth files are 16-bit PNG (x depth_scale) or EXR (float metres). Rig frame i is
/// the i-th depth frame of every camera.
class TumDatasetReader : public FrameSource {
 public:
  explicit TumDatasetReader(std::string directory, double association_tolerance_s = 0.02);
  TumDatasetReader(std::string directory, const SourceOptions& options);
  const RigCalibration& calibration() const override { return calibration_; }
  std::size_t size() const override { return size_; }
  RigFrame read(std::size_t index) const override;
  const std::string& directory() const { return directory_; }
  /// Ground-truth camera poses of camera `camera` (`camN/groundtruth.txt`; a plain TUM
  /// directory's `groundtruth.txt`), empty if absent.
  Trajectory groundTruth(int camera) const override;
  /// `cart/odometry.txt` when the dataset has it.
  const WheelOdometry* odometry() const override { return odometry_ ? &*odometry_ : nullptr; }
  /// `cart/imu.txt` when the dataset has it.
  const ImuLog* imu() const override { return imu_ ? &*imu_ : nullptr; }
  std::string describe() const override { return directory_; }
  /// True for a plain TUM RGB-D directory.
  bool plainTum() const { return plain_; }

  /// The cameras' frames rig frame `index` holds (groupRigFrames).
  const std::vector<RigMember>& members(std::size_t index) const { return schedule_.at(index); }
  /// One camera's files of rig frame `index`, undecoded (for converters that keep the bytes);
  /// throws std::out_of_range if the camera has no frame in it.
  struct Files {
    double t_depth = 0;
    std::string depth_path;
    std::optional<double> t_color;
    std::optional<std::string> color_path;
  };
  Files files(std::size_t index, int camera) const;
  /// Depth in metres of a depth file (PNG x depth_scale, or EXR), checked against the camera.
  cv::Mat readDepth(const std::string& path, int camera) const;

 private:
  struct Entry {
    double t;
    std::string path;
  };
  struct CameraFiles {
    std::string dir;
    std::vector<Entry> depth;
    std::vector<std::optional<Entry>> rgb;  // associated to each depth entry
  };
  std::string directory_;
  bool plain_ = false;
  RigCalibration calibration_;
  std::vector<CameraFiles> cameras_;
  RigSchedule schedule_;
  std::size_t size_ = 0;
  std::optional<WheelOdometry> odometry_;
  std::optional<ImuLog> imu_;
};

struct DatasetWriteOptions {
  /// Color camera images (Frame::color) as `jpg` (what a Kinect v2 delivers: it compresses
  /// color on the device) or `png`. Color registered to depth (Frame::bgr) is always PNG.
  std::string color_format = "jpg";
  int jpeg_quality = 90;
  /// Also each depth frame as EXR (`camN/exr/STAMP.exr`, see core/DepthExr.hpp) with its
  /// ground-truth channels when the frame carries them.
  bool exr = false;
  /// 16-bit depth PNG units per metre for the simulator's datasets (TUM: 5000; many real
  /// recordings store millimetres, 1000). Writers given a calibration use the calibration's.
  double depth_scale = 5000.0;
};

/// Writes a dataset frame by frame; `finish()` closes the index files. Depth is written as
/// 16-bit PNG (metres x depth_scale), color as the options say.
class TumDatasetWriter {
 public:
  TumDatasetWriter(std::string directory, RigCalibration calibration, DatasetWriteOptions options = {});
  ~TumDatasetWriter();
  /// Writes one rig frame. `T_world_cam`, if given, is each camera's true pose (sim only).
  void write(const RigFrame& frame, const std::vector<Eigen::Isometry3d>* T_world_cam = nullptr);
  /// One camera's frame already encoded (converters keep a recording's bytes): depth as a
  /// 16-bit PNG in the calibration's depth scale, color as `color_ext` bytes (the color
  /// camera's image when the calibration has one, else registered to depth).
  struct Encoded {
    int camera = 0;
    double t_depth = 0;
    std::vector<unsigned char> depth_png;
    double t_color = 0;
    std::vector<unsigned char> color;  ///< empty: no color
    std::string color_ext = "png";
    std::vector<char> exr;             ///< empty: none
  };
  void writeEncoded(const Encoded& frame);
  /// A ground-truth pose of camera `camera` (camN/groundtruth.txt, written by finish()).
  void addGroundTruth(int camera, double t, const Eigen::Isometry3d& T_world_cam);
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
