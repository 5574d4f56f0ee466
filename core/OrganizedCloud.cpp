#include "core/OrganizedCloud.hpp"

#include <cmath>

namespace scanbench {

namespace {

/// Summed-area table of a W x H field, one extra row and column of zeros.
class IntegralImage {
 public:
  IntegralImage(int w, int h) : w_(w + 1), sum_((w + 1) * (h + 1), 0.0) {}
  void build(int w, int h, const std::vector<double>& values) {
    for (int v = 0; v < h; ++v) {
      double row = 0;
      for (int u = 0; u < w; ++u) {
        row += values[v * w + u];
        sum_[(v + 1) * w_ + (u + 1)] = sum_[v * w_ + (u + 1)] + row;
      }
    }
  }
  /// Sum over the inclusive box [u0, u1] x [v0, v1].
  double box(int u0, int v0, int u1, int v1) const {
    return sum_[(v1 + 1) * w_ + (u1 + 1)] - sum_[v0 * w_ + (u1 + 1)] -
           sum_[(v1 + 1) * w_ + u0] + sum_[v0 * w_ + u0];
  }

 private:
  int w_;
  std::vector<double> sum_;
};

}  // namespace

OrganizedCloud makeOrganizedCloud(const cv::Mat& depth_m, const PinholeCamera& camera,
                                  const NormalOptions& options) {
  CV_Assert(depth_m.type() == CV_32FC1);
  const int w = depth_m.cols, h = depth_m.rows;
  OrganizedCloud cloud;
  cloud.width = w;
  cloud.height = h;
  const std::size_t n = static_cast<std::size_t>(w) * h;
  cloud.points.assign(n, Eigen::Vector3f::Zero());
  cloud.normals.assign(n, Eigen::Vector3f::Zero());
  cloud.valid.assign(n, 0);
  cloud.has_normal.assign(n, 0);

  CV_Assert(w == camera.width && h == camera.height);
  const auto rays = sharedPixelRays(camera);
  std::vector<double> count(n, 0.0), x(n, 0.0), y(n, 0.0), z(n, 0.0), zz(n, 0.0);
  for (int v = 0; v < h; ++v) {
    const float* row = depth_m.ptr<float>(v);
    for (int u = 0; u < w; ++u) {
      const float d = row[u];
      if (!(d > 0.0f) || !std::isfinite(d)) continue;
      const int i = v * w + u;
      const Eigen::Vector2f& ray = (*rays)[i];
      const Eigen::Vector3d p(double(ray.x()) * d, double(ray.y()) * d, d);
      cloud.points[i] = p.cast<float>();
      cloud.valid[i] = 1;
      count[i] = 1;
      x[i] = p.x();
      y[i] = p.y();
      z[i] = p.z();
      zz[i] = p.z() * p.z();
    }
  }
  IntegralImage I_count(w, h), I_x(w, h), I_y(w, h), I_z(w, h), I_zz(w, h);
  I_count.build(w, h, count);
  I_x.build(w, h, x);
  I_y.build(w, h, y);
  I_z.build(w, h, z);
  I_zz.build(w, h, zz);

  const int r = options.window_radius_px;
  const int full = (2 * r + 1) * (2 * r + 1);
  const double max_var = options.max_depth_std_m * options.max_depth_std_m;
  // Mean point of the window centred at (u, v), if the window is complete and edge-free.
  auto mean_at = [&](int u, int v, Eigen::Vector3d* mean) {
    if (u - r < 0 || v - r < 0 || u + r >= w || v + r >= h) return false;
    const double c = I_count.box(u - r, v - r, u + r, v + r);
    if (c < full) return false;
    const double mz = I_z.box(u - r, v - r, u + r, v + r) / c;
    if (I_zz.box(u - r, v - r, u + r, v + r) / c - mz * mz > max_var) return false;
    *mean = {I_x.box(u - r, v - r, u + r, v + r) / c, I_y.box(u - r, v - r, u + r, v + r) / c, mz};
    return true;
  };
  for (int v = 0; v < h; ++v) {
    for (int u = 0; u < w; ++u) {
      const int i = v * w + u;
      if (!cloud.valid[i]) continue;
      Eigen::Vector3d l, rgt, up, down;
      if (!mean_at(u - r, v, &l) || !mean_at(u + r, v, &rgt) || !mean_at(u, v - r, &up) ||
          !mean_at(u, v + r, &down))
        continue;
      Eigen::Vector3d nrm = (rgt - l).cross(down - up);
      const double len = nrm.norm();
      if (len < 1e-12) continue;
      nrm /= len;
      if (nrm.dot(cloud.points[i].cast<double>()) > 0) nrm = -nrm;
      cloud.normals[i] = nrm.cast<float>();
      cloud.has_normal[i] = 1;
    }
  }
  return cloud;
}

}  // namespace scanbench
