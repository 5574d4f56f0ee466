#include "core/Calibration.hpp"

#include <filesystem>
#include <fstream>
#include <opencv2/core.hpp>
#include <opencv2/core/eigen.hpp>

#include "core/Error.hpp"
#include "core/Pose.hpp"

namespace scanbench {

namespace {

void writeIntrinsics(cv::FileStorage& fs, const PinholeCamera& k) {
  fs << "width" << k.width << "height" << k.height << "fx" << k.fx << "fy" << k.fy << "cx" << k.cx
     << "cy" << k.cy << "k1" << k.k1 << "k2" << k.k2 << "p1" << k.p1 << "p2" << k.p2 << "k3" << k.k3;
}

cv::Mat toCv(const Eigen::Isometry3d& T) {
  cv::Mat m;
  cv::eigen2cv(Eigen::Matrix4d(T.matrix()), m);
  return m;
}

}  // namespace

std::string formatCalibration(const RigCalibration& calibration) {
  cv::FileStorage fs(".yaml", cv::FileStorage::WRITE | cv::FileStorage::MEMORY);
  fs << "depth_scale" << calibration.depth_scale;
  fs << "cameras" << "[";
  for (const auto& c : calibration.cameras) {
    fs << "{" << "name" << c.name;
    writeIntrinsics(fs, c.intrinsics);
    fs << "T_cart_cam" << toCv(c.T_cart_cam) << "clock_offset_s" << c.clock_offset_s;
    if (c.color) {
      fs << "color" << "{";
      writeIntrinsics(fs, c.color->intrinsics);
      fs << "T_depth_color" << toCv(c.color->T_depth_color) << "}";
    }
    fs << "}";
  }
  fs << "]";
  return fs.releaseAndGetString();
}

void writeCalibration(const std::string& path, const RigCalibration& calibration) {
  const std::string tmp = path + ".partial.yaml";
  {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    out << formatCalibration(calibration);
    if (!out) throw std::runtime_error(tmp + ": cannot write");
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

template <typename T>
T optional(const cv::FileNode& node, const char* key, T fallback) {
  const cv::FileNode n = node[key];
  if (n.empty()) return fallback;
  T value;
  n >> value;
  return value;
}

/// Intrinsics; distortion coefficients are optional (0 when absent: a pinhole camera).
PinholeCamera readIntrinsics(const cv::FileNode& node, const std::string& where) {
  PinholeCamera k;
  k.width = required<int>(node, "width", where);
  k.height = required<int>(node, "height", where);
  k.fx = required<double>(node, "fx", where);
  k.fy = required<double>(node, "fy", where);
  k.cx = required<double>(node, "cx", where);
  k.cy = required<double>(node, "cy", where);
  k.k1 = optional<double>(node, "k1", 0.0);
  k.k2 = optional<double>(node, "k2", 0.0);
  k.p1 = optional<double>(node, "p1", 0.0);
  k.p2 = optional<double>(node, "p2", 0.0);
  k.k3 = optional<double>(node, "k3", 0.0);
  std::string error;
  if (!k.IsValid(&error)) throw InputError(where + ": " + error);
  return k;
}

Eigen::Isometry3d readPose(const cv::FileNode& node, const char* key, const std::string& where) {
  cv::Mat T = required<cv::Mat>(node, key, where);
  if (T.rows != 4 || T.cols != 4) throw InputError(where + ": " + key + " must be 4x4");
  Eigen::Matrix4d M;
  cv::cv2eigen(T, M);
  if ((M.topLeftCorner<3, 3>() * M.topLeftCorner<3, 3>().transpose() - Eigen::Matrix3d::Identity())
          .norm() > 1e-6)
    throw InputError(where + ": " + key + " rotation is not orthonormal");
  Eigen::Isometry3d pose;
  pose.matrix() = M;
  return orthonormalized(pose);
}

RigCalibration parse(const cv::FileStorage& fs, const std::string& path) {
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
    c.intrinsics = readIntrinsics(node, where);
    c.T_cart_cam = readPose(node, "T_cart_cam", where);
    c.clock_offset_s = required<double>(node, "clock_offset_s", where);
    if (const cv::FileNode color = node["color"]; !color.empty()) {
      if (!color.isMap()) throw InputError(where + ": 'color' must be a map");
      ColorCameraCalibration cc;
      cc.intrinsics = readIntrinsics(color, where + ".color");
      cc.T_depth_color = readPose(color, "T_depth_color", where + ".color");
      c.color = cc;
    }
    calibration.cameras.push_back(c);
  }
  return calibration;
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
  return parse(fs, path);
}

RigCalibration parseCalibration(const std::string& text, const std::string& where) {
  cv::FileStorage fs;
  try {
    if (!fs.open(text, cv::FileStorage::READ | cv::FileStorage::MEMORY)) throw InputError(where + ": cannot be read");
  } catch (const cv::Exception& e) {
    throw InputError(where + ": not a valid calibration (" + e.err + ")");
  }
  return parse(fs, where);
}

}  // namespace scanbench
