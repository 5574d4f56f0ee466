#include "core/Calibration.hpp"

#include <filesystem>
#include <opencv2/core.hpp>
#include <opencv2/core/eigen.hpp>

#include "core/Error.hpp"
#include "core/Pose.hpp"

namespace scanbench {

void writeCalibration(const std::string& path, const RigCalibration& calibration) {
  const std::string tmp = path + ".partial.yaml";
  {
    cv::FileStorage fs(tmp, cv::FileStorage::WRITE);
    fs << "depth_scale" << calibration.depth_scale;
    fs << "cameras" << "[";
    for (const auto& c : calibration.cameras) {
      cv::Mat T;
      cv::eigen2cv(Eigen::Matrix4d(c.T_cart_cam.matrix()), T);
      fs << "{" << "name" << c.name << "width" << c.intrinsics.width << "height"
         << c.intrinsics.height << "fx" << c.intrinsics.fx << "fy" << c.intrinsics.fy << "cx"
         << c.intrinsics.cx << "cy" << c.intrinsics.cy << "T_cart_cam" << T << "clock_offset_s"
         << c.clock_offset_s << "}";
    }
    fs << "]";
  }
  std::filesystem::rename(tmp, path);
}

namespace {

template <typename T>
T required(const cv::FileNode& node, const char* key, const std::string& where) {
  const cv::FileNode n = node[key];
  if (n.empty()) throw InputError(where + ": missing field '" + key + "'");
  T value;
  n >> value;
  return value;
}

}  // namespace

RigCalibration readCalibration(const std::string& path) {
  if (!std::filesystem::exists(path)) throw InputError(path + ": calibration file not found");
  cv::FileStorage fs;
  try {
    if (!fs.open(path, cv::FileStorage::READ)) throw InputError(path + ": cannot be read");
  } catch (const cv::Exception& e) {
    throw InputError(path + ": not a valid calibration file (" + e.err + ")");
  }
  RigCalibration calibration;
  calibration.depth_scale = required<double>(fs.root(), "depth_scale", path);
  if (!(calibration.depth_scale > 0)) throw InputError(path + ": depth_scale must be > 0");
  const cv::FileNode cams = fs["cameras"];
  if (cams.empty() || !cams.isSeq() || cams.size() == 0)
    throw InputError(path + ": 'cameras' must be a non-empty list");
  int i = 0;
  for (const auto& node : cams) {
    const std::string where = path + ": cameras[" + std::to_string(i++) + "]";
    CameraCalibration c;
    c.name = required<std::string>(node, "name", where);
    c.intrinsics.width = required<int>(node, "width", where);
    c.intrinsics.height = required<int>(node, "height", where);
    c.intrinsics.fx = required<double>(node, "fx", where);
    c.intrinsics.fy = required<double>(node, "fy", where);
    c.intrinsics.cx = required<double>(node, "cx", where);
    c.intrinsics.cy = required<double>(node, "cy", where);
    cv::Mat T = required<cv::Mat>(node, "T_cart_cam", where);
    if (T.rows != 4 || T.cols != 4) throw InputError(where + ": T_cart_cam must be 4x4");
    Eigen::Matrix4d M;
    cv::cv2eigen(T, M);
    c.T_cart_cam.matrix() = M;
    if ((M.topLeftCorner<3, 3>() * M.topLeftCorner<3, 3>().transpose() - Eigen::Matrix3d::Identity())
            .norm() > 1e-6)
      throw InputError(where + ": T_cart_cam rotation is not orthonormal");
    c.T_cart_cam = orthonormalized(c.T_cart_cam);
    c.clock_offset_s = required<double>(node, "clock_offset_s", where);
    std::string error;
    if (!c.intrinsics.IsValid(&error)) throw InputError(where + ": " + error);
    calibration.cameras.push_back(c);
  }
  return calibration;
}

}  // namespace scanbench
