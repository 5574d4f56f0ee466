#pragma once
/// ROS 1 bags (rosbag_storage, Debian's librosbag-storage-dev) as a FrameSource, and written
/// from a dataset: the topics iai_kinect2's kinect2_bridge publishes, so that a bag recorded
/// on a real rig is read unchanged and a simulated run round-trips through a bag.
///
/// Per camera, under a base name (`/kinect2` for kinect2_bridge, `/camN` for this project):
///   BASE/sd/image_depth_rect or BASE/sd/image_depth   sensor_msgs/Image, 16UC1 (mm) or 32FC1 (m)
///     (also BASE/qhd/... or BASE/hd/..., depth registered to that color resolution)
///   BASE/sd/camera_info                                sensor_msgs/CameraInfo of the depth images
///   BASE/sd/image_color_rect[/compressed]              color registered to depth (same size)
///   BASE/hd/image_color[_rect][/compressed]            the color camera's own image; registered to
///                                                      depth with the calibration's color camera
///   BASE/groundtruth                                   geometry_msgs/PoseStamped (simulation)
/// and for the rig:
///   /scanbench/calibration                             std_msgs/String: calibration.yaml's text
///   /cart/odom                                         nav_msgs/Odometry (distance along x)
///   /cart/imu                                          sensor_msgs/Imu (rates and specific force, cart axes)
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "core/FrameSource.hpp"
#include "core/TumDataset.hpp"

namespace scanbench {

/// Reads one bag, or several (one per camera, or split by time): the cameras are the bases
/// that have a depth topic, in name order. Calibration, first found: SourceOptions'
/// calibration file; the bag's /scanbench/calibration; the camera_info topics (one camera at
/// the rig origin; several cameras need a calibration). 16UC1 depth is in millimetres unless
/// SourceOptions::depth_scale says otherwise. Throws InputError naming the bag, topic and
/// message on anything it cannot read.
class RosbagReader : public FrameSource {
 public:
  explicit RosbagReader(std::vector<std::string> bags, const SourceOptions& options = {});
  ~RosbagReader() override;
  const RigCalibration& calibration() const override;
  std::size_t size() const override;
  RigFrame read(std::size_t index) const override;
  const WheelOdometry* odometry() const override;
  const ImuLog* imu() const override;
  Trajectory groundTruth(int camera) const override;
  std::string describe() const override;

  struct CameraTopics {
    std::string base;         ///< e.g. /kinect2
    std::string depth;        ///< the depth topic read
    std::string color;        ///< the color topic read, empty if none
    bool color_registered = false;  ///< color already registered to depth
    std::size_t depth_messages = 0;
  };
  const std::vector<CameraTopics>& topics() const;

  /// One camera's frame as it is stored: depth as 16-bit units (`depth_units_per_m`) or float
  /// metres, color as its compressed bytes (`color_format` jpg/png) or decoded BGR.
  struct Stored {
    double t_depth = 0;
    cv::Mat depth;                 ///< CV_16UC1 or CV_32FC1
    double depth_units_per_m = 0;  ///< for CV_16UC1
    bool has_color = false;
    double t_color = 0;
    std::vector<unsigned char> color_bytes;
    std::string color_format;      ///< "jpg" or "png" when color_bytes is set
    cv::Mat color_bgr;             ///< when the bag stores raw pixels
  };
  /// Camera `camera`'s frame in rig frame `index`; std::out_of_range if it has none there.
  Stored stored(std::size_t index, int camera) const;
  /// The cameras' frames rig frame `index` holds (groupRigFrames).
  const std::vector<RigMember>& members(std::size_t index) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// The bags of `path`: itself when it is a file, a directory's *.bag files in name order (none:
/// empty). Throws InputError when the path does not exist.
std::vector<std::string> bagFiles(const std::string& path);

struct RosbagWriteOptions {
  /// Depth as kinect2_bridge publishes it (16UC1, millimetres) or float metres (32FC1:
  /// exactly the dataset's depth, whatever its scale).
  std::string depth_encoding = "16UC1";
  bool lz4 = true;  ///< LZ4-compressed chunks
};

/// Writes `dataset` (this project's layout) as a bag: the topics above, depth frames with their
/// camera_info, color as stored (the color camera's JPEG or PNG bytes unchanged on
/// BASE/hd/image_color/compressed; registered color as BASE/sd/image_color_rect), ground
/// truth, odometry and calibration. Written to `path`.partial and renamed on success.
void writeRosbag(const TumDatasetReader& dataset, const std::string& path, const RosbagWriteOptions& options = {},
                 const std::function<void(std::size_t, std::size_t)>& progress = {});

/// Writes the bag's frames as a dataset in this project's layout into `directory` (created):
/// bytes kept where they are compressed, 16UC1 depth kept as is (depth scale = the bag's
/// units), 32FC1 depth at TUM's 5000 per metre. Ground truth and odometry when the bag has
/// them. Returns the number of rig frames.
std::size_t convertRosbag(const RosbagReader& bag, const std::string& directory,
                          const std::function<void(std::size_t, std::size_t)>& progress = {});

}  // namespace scanbench
