#include "core/OrganizedCloud.hpp"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <cmath>

namespace scanbench {

namespace {

/// Window sums of a summed-area table: count, x, y, z, z^2, then the other second moments.
struct Sums {
  double c = 0, x = 0, y = 0, z = 0, zz = 0, xx = 0, xy = 0, xz = 0, yy = 0, yz = 0;
  Sums& operator+=(const Sums& o) {
    c += o.c, x += o.x, y += o.y, z += o.z, zz += o.zz;
    xx += o.xx, xy += o.xy, xz += o.xz, yy += o.yy, yz += o.yz;
    return *this;
  }
  Sums& operator-=(const Sums& o) {
    c -= o.c, x -= o.x, y -= o.y, z -= o.z, zz -= o.zz;
    xx -= o.xx, xy -= o.xy, xz -= o.xz, yy -= o.yy, yz -= o.yz;
    return *this;
  }
};

/// A window's spread along a normal: n^T C n, C the covariance of its points about their mean m.
double spreadAlong(const Sums& s, const Eigen::Vector3d& m, const Eigen::Vector3d& n) {
  const double cxx = s.xx / s.c - m.x() * m.x(), cxy = s.xy / s.c - m.x() * m.y(), cxz = s.xz / s.c - m.x() * m.z();
  const double cyy = s.yy / s.c - m.y() * m.y(), cyz = s.yz / s.c - m.y() * m.z(), czz = s.zz / s.c - m.z() * m.z();
  return n.x() * n.x() * cxx + n.y() * n.y() * cyy + n.z() * n.z() * czz +
         2 * (n.x() * n.y() * cxy + n.x() * n.z() * cxz + n.y() * n.z() * cyz);
}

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
  cloud.edge_normal.assign(n, 0);
  cloud.planar.assign(n, 0);

  CV_Assert(w == camera.width && h == camera.height);
  const auto rays = sharedPixelRays(camera);
  // Rows are independent in every pass but the summed-area table's: the result does not depend
  // on the thread count.
  auto rows = [&](auto&& body) {
    tbb::parallel_for(tbb::blocked_range<int>(0, h, 16), [&](const tbb::blocked_range<int>& range) {
      for (int v = range.begin(); v != range.end(); ++v) body(v);
    });
  };
  auto point = [&](int i, float d) {
    const Eigen::Vector2f& ray = (*rays)[i];
    return Eigen::Vector3d(double(ray.x()) * d, double(ray.y()) * d, d);
  };
  rows([&](int v) {
    const float* row = depth_m.ptr<float>(v);
    for (int u = 0; u < w; ++u) {
      const float d = row[u];
      if (!(d > 0.0f) || !std::isfinite(d)) continue;
      const int i = v * w + u;
      cloud.points[i] = point(i, d).cast<float>();
      cloud.valid[i] = 1;
    }
  });
  // Summed-area table, one extra row and column of zeros (double: sums of 200k depths). Rows'
  // prefix sums in parallel, then the columns' in parallel blocks: each entry is the same sum
  // (row prefix + the entry above) as a serial sweep, so the table does not depend on threads.
  const int W = w + 1;
  std::vector<Sums> table(static_cast<std::size_t>(W) * (h + 1));
  rows([&](int v) {
    Sums row;
    const float* depth = depth_m.ptr<float>(v);
    for (int u = 0; u < w; ++u) {
      const int i = v * w + u;
      if (cloud.valid[i]) {
        const Eigen::Vector3d p = point(i, depth[u]);
        row += Sums{1.0,           p.x(),         p.y(),         p.z(),         p.z() * p.z(),
                    p.x() * p.x(), p.x() * p.y(), p.x() * p.z(), p.y() * p.y(), p.y() * p.z()};
      }
      table[(v + 1) * W + (u + 1)] = row;
    }
  });
  constexpr int kColumns = 64;
  tbb::parallel_for(0, (w + kColumns - 1) / kColumns, [&](int block) {
    const int u0 = block * kColumns + 1, u1 = std::min(W, u0 + kColumns);
    for (int v = 1; v < h; ++v)
      for (int u = u0; u < u1; ++u) table[(v + 1) * W + u] += table[v * W + u];
  });
  auto box = [&](int u0, int v0, int u1, int v1) {
    Sums s = table[(v1 + 1) * W + (u1 + 1)];
    s -= table[v0 * W + (u1 + 1)];
    s -= table[(v1 + 1) * W + u0];
    s += table[v0 * W + u0];
    return s;
  };

  const int r = options.window_radius_px;
  const double max_var = options.max_depth_std_m * options.max_depth_std_m;
  const double max_spread = options.max_plane_residual_m * options.max_plane_residual_m;
  // The mean point of the window of radius `radius` centred at (u, v), where the window lies in
  // the image, is complete and is edge-free (its depth spread within max_depth_std_m).
  auto window_mean = [&](int u, int v, int radius, Eigen::Vector3d* m) {
    if (u - radius < 0 || v - radius < 0 || u + radius >= w || v + radius >= h) return false;
    const Sums s = box(u - radius, v - radius, u + radius, v + radius);
    if (s.c < (2 * radius + 1) * (2 * radius + 1)) return false;
    const double mz = s.z / s.c;
    if (s.zz / s.c - mz * mz > max_var) return false;
    *m = {s.x / s.c, s.y / s.c, mz};
    return true;
  };
  std::vector<Eigen::Vector3d> mean(n);
  std::vector<unsigned char> mean_ok(n, 0);
  rows([&](int v) {
    for (int u = 0; u < w; ++u) mean_ok[v * w + u] = window_mean(u, v, r, &mean[v * w + u]);
  });
  // Normal: central differences of the window means r pixels to each side.
  rows([&](int v) {
    if (v - r < 0 || v + r >= h) return;
    for (int u = r; u + r < w; ++u) {
      const int i = v * w + u;
      if (!cloud.valid[i]) continue;
      const int l = i - r, rg = i + r, up = i - r * w, dn = i + r * w;
      if (!mean_ok[l] || !mean_ok[rg] || !mean_ok[up] || !mean_ok[dn]) continue;
      Eigen::Vector3d nrm = (mean[rg] - mean[l]).cross(mean[dn] - mean[up]);
      const double len = nrm.norm();
      if (len < 1e-12) continue;
      nrm /= len;
      if (nrm.dot(cloud.points[i].cast<double>()) > 0) nrm = -nrm;
      cloud.normals[i] = nrm.cast<float>();
      cloud.has_normal[i] = 1;
      if (!mean_ok[i]) continue;
      cloud.planar[i] = spreadAlong(box(u - r, v - r, u + r, v + r), mean[i], nrm) <= max_spread;
    }
  });
  // Near edges, the smaller windows: the same test and differences, from the same table.
  if (const int e = options.edge_radius_px; e > 0 && e < r) {
    rows([&](int v) {
      for (int u = 0; u < w; ++u) {
        const int i = v * w + u;
        if (!cloud.valid[i] || cloud.has_normal[i]) continue;
        Eigen::Vector3d l, rg, up, dn;
        if (!window_mean(u - e, v, e, &l) || !window_mean(u + e, v, e, &rg) || !window_mean(u, v - e, e, &up) ||
            !window_mean(u, v + e, e, &dn))
          continue;
        Eigen::Vector3d nrm = (rg - l).cross(dn - up), m;
        const double len = nrm.norm();
        if (len < 1e-12 || !window_mean(u, v, e, &m)) continue;
        nrm /= len;
        // Only where the pixel's own small window lies on one surface: mixed pixels between
        // two (the edge itself) scatter off its plane.
        if (spreadAlong(box(u - e, v - e, u + e, v + e), m, nrm) > max_spread) continue;
        if (nrm.dot(cloud.points[i].cast<double>()) > 0) nrm = -nrm;
        cloud.normals[i] = nrm.cast<float>();
        cloud.edge_normal[i] = 1;
      }
    });
  }
  return cloud;
}

const Texture& OrganizedCloud::texture(const PhotometricOptions& options) const {
  TextureCache::Entry* entry = nullptr;
  {
    std::lock_guard<std::mutex> lock(texture_cache_->mutex);
    for (auto& e : texture_cache_->entries)
      if (e.blur_px == options.blur_px && e.highpass_radius_px == options.highpass_radius_px) entry = &e;
    if (!entry) {
      entry = &texture_cache_->entries.emplace_back();
      entry->blur_px = options.blur_px;
      entry->highpass_radius_px = options.highpass_radius_px;
    }
  }
  std::call_once(entry->once, [&] {
    // Isolated: a thread waiting in makeTexture's own parallel loops takes no unrelated task
    // that could ask for this texture again.
    tbb::this_task_arena::isolate([&] {
      const cv::Mat mask(height, width, CV_8UC1, const_cast<unsigned char*>(valid.data()));
      entry->texture = makeTexture(bgr, mask, options);
    });
  });
  return entry->texture;
}

}  // namespace scanbench
