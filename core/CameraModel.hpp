#pragma once
/// Pinhole camera with Brown-Conrady distortion in the OpenCV optical frame (x right, y down,
/// z forward), with OpenCV's coefficient convention (k1, k2, p1, p2, k3).
#include <Eigen/Core>
#include <memory>
#include <string>
#include <vector>

namespace scanbench {

/// Intrinsics of a camera; pixel (u, v) centres are at integer coordinates. Images are raw
/// (distorted): project() distorts, unproject() undistorts.
struct PinholeCamera {
  int width = 512;
  int height = 424;
  // Kinect v2 factory depth (IR) intrinsics of one unit, as libfreenect2 reads them from the
  // device (Freenect2Device::IrCameraParams).
  double fx = 365.456;
  double fy = 365.456;
  double cx = 254.878;
  double cy = 205.395;
  double k1 = 0.0905474;
  double k2 = -0.26819;
  double k3 = 0.0950862;
  double p1 = 0.0;
  double p2 = 0.0;

  bool hasDistortion() const { return k1 != 0 || k2 != 0 || k3 != 0 || p1 != 0 || p2 != 0; }
  /// Distorted normalised coordinates of undistorted ones (x/z, y/z).
  Eigen::Vector2d distort(const Eigen::Vector2d& x) const {
    const double r2 = x.squaredNorm();
    const double radial = 1 + r2 * (k1 + r2 * (k2 + r2 * k3));
    const double xy = x.x() * x.y();
    return {x.x() * radial + 2 * p1 * xy + p2 * (r2 + 2 * x.x() * x.x()),
            x.y() * radial + p1 * (r2 + 2 * x.y() * x.y()) + 2 * p2 * xy};
  }
  /// Undistorted normalised coordinates of distorted ones (Newton's method; exact to 1e-12
  /// within the image of a Kinect-like lens).
  Eigen::Vector2d undistort(const Eigen::Vector2d& xd) const;
  /// Point in the camera frame of pixel (u, v) at depth z (along the optical axis).
  Eigen::Vector3d unproject(double u, double v, double z) const {
    Eigen::Vector2d x((u - cx) / fx, (v - cy) / fy);
    if (hasDistortion()) x = undistort(x);
    return {x.x() * z, x.y() * z, z};
  }
  /// Pixel of a camera-frame point; z must be positive.
  /// Points beyond the radius where the radial distortion turns back (which a valid lens puts
  /// outside its image) project far outside the image rather than folding back into it.
  Eigen::Vector2d project(const Eigen::Vector3d& p) const {
    Eigen::Vector2d x(p.x() / p.z(), p.y() / p.z());
    if (hasDistortion()) {
      const double r2 = x.squaredNorm();
      if (1 + r2 * (3 * k1 + r2 * (5 * k2 + r2 * 7 * k3)) <= 0) return {-1e9, -1e9};
      x = distort(x);
    }
    return {fx * x.x() + cx, fy * x.y() + cy};
  }
  /// d project / d p (2 x 3, pixels per metre) at a camera-frame point with positive z (inline:
  /// the color term asks for it at every correspondence).
  Eigen::Matrix<double, 2, 3> projectJacobian(const Eigen::Vector3d& p) const {
    const double iz = 1.0 / p.z();
    const double x = p.x() * iz, y = p.y() * iz;
    Eigen::Matrix<double, 2, 3> dn;  // normalised coordinates by the point
    dn << iz, 0, -x * iz, 0, iz, -y * iz;
    Eigen::Matrix2d dd = Eigen::Matrix2d::Identity();  // distorted by normalised coordinates
    if (hasDistortion()) {
      const double r2 = x * x + y * y;
      const double radial = 1 + r2 * (k1 + r2 * (k2 + r2 * k3));
      const double dradial = k1 + r2 * (2 * k2 + r2 * 3 * k3);  // d radial / d r2
      dd(0, 0) = radial + 2 * x * x * dradial + 2 * p1 * y + 6 * p2 * x;
      dd(0, 1) = 2 * x * y * dradial + 2 * p1 * x + 2 * p2 * y;
      dd(1, 0) = 2 * x * y * dradial + 2 * p1 * x + 2 * p2 * y;
      dd(1, 1) = radial + 2 * y * y * dradial + 6 * p1 * y + 2 * p2 * x;
    }
    Eigen::Matrix2d f;
    f << fx, 0, 0, fy;
    return f * dd * dn;
  }

  /// The same pinhole without distortion.
  PinholeCamera undistorted() const {
    PinholeCamera c = *this;
    c.k1 = c.k2 = c.k3 = c.p1 = c.p2 = 0;
    return c;
  }
  bool IsValid(std::string* error) const;
};

/// Undistorted normalised coordinates (x/z, y/z) of every pixel, row-major: back-projection of
/// a raw image at a multiply per pixel.
std::vector<Eigen::Vector2f> pixelRays(const PinholeCamera& camera);
/// The same, computed once per distinct camera and shared (thread-safe).
std::shared_ptr<const std::vector<Eigen::Vector2f>> sharedPixelRays(const PinholeCamera& camera);

/// A raw image's pixels laid out on its undistorted pinhole's grid (PinholeCamera::undistorted(),
/// same size): each grid pixel takes the raw pixel nearest to where the grid pixel's ray meets
/// the raw image (none, -1, where that falls outside it), and keeps that raw pixel's own ray.
struct UndistortedGrid {
  std::vector<int> raw_pixel;          ///< row-major raw pixel index per grid pixel, or -1
  std::vector<Eigen::Vector2f> rays;   ///< the raw pixel's ray (x/z, y/z); the grid's own where none
};
UndistortedGrid undistortedGrid(const PinholeCamera& camera);
/// The same, computed once per distinct camera and shared (thread-safe).
std::shared_ptr<const UndistortedGrid> sharedUndistortedGrid(const PinholeCamera& camera);

}  // namespace scanbench
