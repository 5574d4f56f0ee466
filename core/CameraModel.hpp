#pragma once
/// Pinhole camera in the OpenCV optical frame (x right, y down, z forward).
#include <Eigen/Core>
#include <string>

namespace scanbench {

/// Intrinsics of a depth camera; pixel (u, v) centres are at integer coordinates.
struct PinholeCamera {
  int width = 512;
  int height = 424;
  double fx = 365.456;  // Kinect v2 factory depth intrinsics of a typical unit
  double fy = 365.456;
  double cx = 254.878;
  double cy = 205.395;

  /// Point in the camera frame of pixel (u, v) at depth z (along the optical axis).
  Eigen::Vector3d unproject(double u, double v, double z) const {
    return {(u - cx) / fx * z, (v - cy) / fy * z, z};
  }
  /// Pixel of a camera-frame point; z must be positive.
  Eigen::Vector2d project(const Eigen::Vector3d& p) const {
    return {fx * p.x() / p.z() + cx, fy * p.y() / p.z() + cy};
  }
  bool IsValid(std::string* error) const;
};

}  // namespace scanbench
