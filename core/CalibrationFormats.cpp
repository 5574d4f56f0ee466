#include "core/CalibrationFormats.hpp"

#include <filesystem>
#include <fstream>
#include <opencv2/core.hpp>
#include <yaml-cpp/yaml.h>

#include "core/Error.hpp"

namespace fs = std::filesystem;

namespace scanbench {

PinholeCamera cameraFromRosCameraInfo(int width, int height, const std::vector<double>& K,
                                      const std::vector<double>& D, const std::string& distortion_model,
                                      const std::string& where) {
  if (K.size() != 9) throw InputError(where + ": camera matrix K must have 9 values, has " + std::to_string(K.size()));
  if (!D.empty() && distortion_model != "plumb_bob" && distortion_model != "rational_polynomial")
    throw InputError(where + ": distortion model '" + distortion_model +
                     "' is not supported (plumb_bob or rational_polynomial)");
  if (D.size() > 5)
    for (std::size_t i = 5; i < D.size(); ++i)
      if (D[i] != 0)
        throw InputError(where + ": rational distortion (k4..k6 non-zero) is not supported");
  if (!D.empty() && D.size() < 4)
    throw InputError(where + ": distortion needs k1 k2 p1 p2 [k3], has " + std::to_string(D.size()) + " values");
  PinholeCamera k;
  k.width = width;
  k.height = height;
  k.fx = K[0];
  k.fy = K[4];
  k.cx = K[2];
  k.cy = K[5];
  k.k1 = D.size() > 0 ? D[0] : 0.0;
  k.k2 = D.size() > 1 ? D[1] : 0.0;
  k.p1 = D.size() > 2 ? D[2] : 0.0;
  k.p2 = D.size() > 3 ? D[3] : 0.0;
  k.k3 = D.size() > 4 ? D[4] : 0.0;
  std::string error;
  if (!k.IsValid(&error)) throw InputError(where + ": " + error);
  return k;
}

namespace {

RigCalibration oneCamera(const PinholeCamera& depth) {
  RigCalibration rig;
  CameraCalibration cam;
  cam.intrinsics = depth;
  rig.cameras.push_back(cam);
  return rig;
}

std::vector<double> yamlNumbers(const YAML::Node& node, const std::string& key, const std::string& where) {
  const YAML::Node n = node[key];
  if (!n) throw InputError(where + ": missing field '" + key + "'");
  const YAML::Node data = n.IsMap() ? n["data"] : n;
  if (!data || !data.IsSequence()) throw InputError(where + ": '" + key + "' must hold a list 'data'");
  std::vector<double> v;
  for (const auto& x : data) v.push_back(x.as<double>());
  return v;
}

RigCalibration readCameraInfoYaml(const std::string& path, const YAML::Node& root) {
  try {
    const int width = root["image_width"] ? root["image_width"].as<int>() : 0;
    const int height = root["image_height"] ? root["image_height"].as<int>() : 0;
    if (width <= 0 || height <= 0) throw InputError(path + ": image_width and image_height must be positive");
    const std::vector<double> K = yamlNumbers(root, "camera_matrix", path);
    std::vector<double> D;
    if (root["distortion_coefficients"]) D = yamlNumbers(root, "distortion_coefficients", path);
    const std::string model = root["distortion_model"] ? root["distortion_model"].as<std::string>() : "plumb_bob";
    return oneCamera(cameraFromRosCameraInfo(width, height, K, D, model, path));
  } catch (const YAML::Exception& e) {
    throw InputError(path + ":" + std::to_string(e.mark.line + 1) + ": " + e.msg);
  }
}

cv::Mat requiredMat(const cv::FileStorage& fs, const char* key, int rows, int cols, const std::string& where) {
  cv::Mat m;
  fs[key] >> m;
  if (m.empty()) throw InputError(where + ": missing field '" + std::string(key) + "'");
  if (m.rows * m.cols != rows * cols || (rows > 1 && cols > 1 && (m.rows != rows || m.cols != cols)))
    throw InputError(where + ": '" + std::string(key) + "' must be " + std::to_string(rows) + "x" + std::to_string(cols));
  m.convertTo(m, CV_64F);
  return m.reshape(1, rows);
}

cv::FileStorage openOpenCvYaml(const std::string& path) {
  cv::FileStorage fs;
  try {
    if (!fs.open(path, cv::FileStorage::READ)) throw InputError(path + ": cannot be read");
  } catch (const cv::Exception& e) {
    throw InputError(path + ": not an OpenCV YAML file (" + e.err + ")");
  }
  return fs;
}

/// kinect2_calibration stores intrinsics without the image size: the Kinect v2's own sizes.
PinholeCamera readIaiIntrinsics(const std::string& path, int width, int height) {
  const cv::FileStorage fs = openOpenCvYaml(path);
  const cv::Mat K = requiredMat(fs, "cameraMatrix", 3, 3, path);
  cv::Mat D;
  fs["distortionCoefficients"] >> D;
  std::vector<double> d;
  if (!D.empty()) {
    D.convertTo(D, CV_64F);
    d.assign(D.ptr<double>(), D.ptr<double>() + D.total());
  }
  return cameraFromRosCameraInfo(width, height, std::vector<double>(K.ptr<double>(), K.ptr<double>() + 9), d,
                                 d.size() > 5 ? "rational_polynomial" : "plumb_bob", path);
}

RigCalibration readIaiFolder(const std::string& dir, double* depth_shift_mm) {
  const std::string ir = dir + "/calib_ir.yaml";
  if (!fs::exists(ir))
    throw InputError(dir + ": not an iai_kinect2 calibration folder (no calib_ir.yaml)");
  RigCalibration rig = oneCamera(readIaiIntrinsics(ir, 512, 424));
  const std::string color = dir + "/calib_color.yaml", pose = dir + "/calib_pose.yaml";
  if (fs::exists(color) != fs::exists(pose))
    throw InputError(dir + ": calib_color.yaml and calib_pose.yaml go together (one of them is missing)");
  if (fs::exists(color)) {
    ColorCameraCalibration cc;
    cc.intrinsics = readIaiIntrinsics(color, 1920, 1080);
    const cv::FileStorage p = openOpenCvYaml(pose);
    const cv::Mat R = requiredMat(p, "rotation", 3, 3, pose);
    const cv::Mat t = requiredMat(p, "translation", 3, 1, pose);
    Eigen::Isometry3d T_color_depth = Eigen::Isometry3d::Identity();
    for (int r = 0; r < 3; ++r) {
      for (int c = 0; c < 3; ++c) T_color_depth.linear()(r, c) = R.at<double>(r, c);
      T_color_depth.translation()(r) = t.at<double>(r, 0);
    }
    const Eigen::Matrix3d RtR = T_color_depth.linear().transpose() * T_color_depth.linear();
    if ((RtR - Eigen::Matrix3d::Identity()).norm() > 1e-4)
      throw InputError(pose + ": 'rotation' is not a rotation matrix");
    if (t.at<double>(0, 0) * t.at<double>(0, 0) + t.at<double>(1, 0) * t.at<double>(1, 0) +
            t.at<double>(2, 0) * t.at<double>(2, 0) > 0.25 * 0.25)
      throw InputError(pose + ": 'translation' is over 25 cm: expected metres between the IR and color cameras");
    cc.T_depth_color = T_color_depth.inverse();
    rig.cameras[0].color = cc;
  }
  if (depth_shift_mm) {
    *depth_shift_mm = 0;
    if (const std::string depth = dir + "/calib_depth.yaml"; fs::exists(depth)) {
      const cv::FileStorage d = openOpenCvYaml(depth);
      if (d["depthShift"].empty()) throw InputError(depth + ": missing field 'depthShift'");
      d["depthShift"] >> *depth_shift_mm;
    }
  }
  return rig;
}

}  // namespace

RigCalibration loadCalibrationFile(const std::string& path, double* depth_shift_mm) {
  if (depth_shift_mm) *depth_shift_mm = 0;
  if (fs::is_directory(path)) return readIaiFolder(path, depth_shift_mm);
  if (!fs::exists(path)) throw InputError(path + ": calibration file not found");
  YAML::Node root;
  try {
    // OpenCV's FileStorage YAML starts with "%YAML:1.0", which yaml-cpp does not take.
    std::ifstream in(path);
    std::string first;
    std::getline(in, first);
    if (first.rfind("%YAML:1.0", 0) == 0) return readCalibration(path);
    root = YAML::LoadFile(path);
  } catch (const YAML::Exception& e) {
    throw InputError(path + ":" + std::to_string(e.mark.line + 1) + ": " + e.msg);
  }
  if (root.IsMap() && root["cameras"]) return readCalibration(path);
  if (root.IsMap() && root["camera_matrix"]) return readCameraInfoYaml(path, root);
  throw InputError(path + ": not a calibration (expected calibration.yaml's 'cameras', a camera_info YAML's "
                   "'camera_matrix', or an iai_kinect2 calibration folder)");
}

}  // namespace scanbench
