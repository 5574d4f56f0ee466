#include "core/CameraModel.hpp"

#include <Eigen/LU>
#include <cmath>
#include <mutex>

namespace scanbench {

Eigen::Vector2d PinholeCamera::undistort(const Eigen::Vector2d& xd) const {
  Eigen::Vector2d x = xd;
  for (int it = 0; it < 20; ++it) {
    const Eigen::Vector2d r = distort(x) - xd;
    if (r.squaredNorm() < 1e-26) break;
    // Jacobian of distort() by central differences (smooth, cheap, no algebra to get wrong).
    const double h = 1e-7;
    Eigen::Matrix2d J;
    J.col(0) = (distort(x + Eigen::Vector2d(h, 0)) - distort(x - Eigen::Vector2d(h, 0))) / (2 * h);
    J.col(1) = (distort(x + Eigen::Vector2d(0, h)) - distort(x - Eigen::Vector2d(0, h))) / (2 * h);
    x -= J.inverse() * r;
  }
  return x;
}

bool PinholeCamera::IsValid(std::string* error) const {
  if (width < 2 || height < 2) {
    if (error) *error = "image size must be at least 2 x 2";
    return false;
  }
  if (!(fx > 0 && fy > 0 && std::isfinite(fx) && std::isfinite(fy) && std::isfinite(cx) && std::isfinite(cy))) {
    if (error) *error = "focal lengths must be positive and finite, the principal point finite";
    return false;
  }
  if (!std::isfinite(k1) || !std::isfinite(k2) || !std::isfinite(k3) || !std::isfinite(p1) ||
      !std::isfinite(p2)) {
    if (error) *error = "distortion coefficients must be finite";
    return false;
  }
  // The distortion must be invertible over the image: walking out from the centre, the
  // distorted radius must grow steadily until it passes the image's farthest corner (with a
  // margin), along both axes. Otherwise some pixels have no ray (the lens folds the image).
  if (hasDistortion()) {
    double corner2 = 0;
    for (double u : {0.0, double(width - 1)})
      for (double v : {0.0, double(height - 1)})
        corner2 = std::max(corner2, std::pow((u - cx) / fx, 2) + std::pow((v - cy) / fy, 2));
    const double target = 1.05 * std::sqrt(corner2);
    for (const Eigen::Vector2d& axis : {Eigen::Vector2d(1, 0), Eigen::Vector2d(0, 1), Eigen::Vector2d(M_SQRT1_2, M_SQRT1_2)}) {
      double previous = 0;
      bool reached = false;
      for (int k = 1; k <= 4000 && !reached; ++k) {
        const double r = 0.001 * k;  // undistorted radius, out to 4
        const double rd = distort(r * axis).norm();
        if (!(rd > previous)) break;
        previous = rd;
        reached = rd >= target;
      }
      if (!reached) {
        if (error) *error = "distortion coefficients fold the image (not invertible over its extent)";
        return false;
      }
    }
  }
  return true;
}

std::vector<Eigen::Vector2f> pixelRays(const PinholeCamera& camera) {
  std::vector<Eigen::Vector2f> rays(static_cast<std::size_t>(camera.width) * camera.height);
  for (int v = 0; v < camera.height; ++v)
    for (int u = 0; u < camera.width; ++u)
      rays[std::size_t(v) * camera.width + u] = camera.unproject(u, v, 1.0).head<2>().cast<float>();
  return rays;
}

namespace {

/// `make(camera)` computed once per distinct camera and shared (thread-safe; the last 16 kept).
template <typename T, typename Make>
std::shared_ptr<const T> perCamera(const PinholeCamera& camera, Make&& make) {
  const auto same = [](const PinholeCamera& a, const PinholeCamera& b) {
    return a.width == b.width && a.height == b.height && a.fx == b.fx && a.fy == b.fy && a.cx == b.cx &&
           a.cy == b.cy && a.k1 == b.k1 && a.k2 == b.k2 && a.k3 == b.k3 && a.p1 == b.p1 && a.p2 == b.p2;
  };
  static std::mutex mutex;
  static std::vector<std::pair<PinholeCamera, std::shared_ptr<const T>>> cache;
  std::lock_guard<std::mutex> lock(mutex);
  for (const auto& [c, value] : cache)
    if (same(c, camera)) return value;
  if (cache.size() >= 16) cache.erase(cache.begin());
  cache.emplace_back(camera, std::make_shared<const T>(make(camera)));
  return cache.back().second;
}

}  // namespace

std::shared_ptr<const std::vector<Eigen::Vector2f>> sharedPixelRays(const PinholeCamera& camera) {
  return perCamera<std::vector<Eigen::Vector2f>>(camera, pixelRays);
}

UndistortedGrid undistortedGrid(const PinholeCamera& camera) {
  const PinholeCamera pinhole = camera.undistorted();
  const auto rays = sharedPixelRays(camera);
  UndistortedGrid grid;
  const std::size_t n = std::size_t(camera.width) * camera.height;
  grid.raw_pixel.assign(n, -1);
  grid.rays.resize(n);
  for (int v = 0; v < camera.height; ++v)
    for (int u = 0; u < camera.width; ++u) {
      const std::size_t i = std::size_t(v) * camera.width + u;
      const Eigen::Vector3d ray = pinhole.unproject(u, v, 1.0);
      const Eigen::Vector2d px = camera.project(ray);
      const long ru = std::lround(px.x()), rv = std::lround(px.y());
      grid.rays[i] = ray.head<2>().cast<float>();
      if (ru < 0 || rv < 0 || ru >= camera.width || rv >= camera.height) continue;
      grid.raw_pixel[i] = int(rv * camera.width + ru);
      grid.rays[i] = (*rays)[std::size_t(grid.raw_pixel[i])];
    }
  return grid;
}

std::shared_ptr<const UndistortedGrid> sharedUndistortedGrid(const PinholeCamera& camera) {
  return perCamera<UndistortedGrid>(camera, undistortedGrid);
}

}  // namespace scanbench
