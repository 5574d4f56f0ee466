#include "core/OrganizedCloud.hpp"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <emmintrin.h>

#include <array>
#include <cmath>
#include <vector>

namespace scanbench {

namespace {

/// Window sums: count, x, y, z, z^2, then the other second moments.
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

/// A window's spread along a normal: n^T C n, C the covariance of its `s.c` points about their
/// mean m (by multiplies with 1 / s.c, not six divisions).
double spreadAlong(const Sums& s, const Eigen::Vector3d& m, const Eigen::Vector3d& n) {
  const double inv_c = 1.0 / s.c;
  const double cxx = s.xx * inv_c - m.x() * m.x(), cxy = s.xy * inv_c - m.x() * m.y(), cxz = s.xz * inv_c - m.x() * m.z();
  const double cyy = s.yy * inv_c - m.y() * m.y(), cyz = s.yz * inv_c - m.y() * m.z(), czz = s.zz * inv_c - m.z() * m.z();
  return n.x() * n.x() * cxx + n.y() * n.y() * cyy + n.z() * n.z() * czz +
         2 * (n.x() * n.y() * cxy + n.x() * n.z() * cxz + n.y() * n.z() * cyz);
}

/// The sums of the (2r + 1)^2 windows centred on one row's pixels, moved down the image a row at
/// a time: each column's sums over the window's rows are kept, and moved down by adding the row
/// that enters and taking off the one that leaves; along the row the window moves the same way.
/// What it reads (the two rows, the columns' sums) stays in cache, where a summed-area table of
/// the whole image (17 MB of sums at 512 x 424) would be read from memory on every pass.
class SlidingWindows {
 public:
  /// `depth`: the image's depths, 0 where invalid; `rays`: each pixel's (x/z, y/z).
  SlidingWindows(const std::vector<float>& depth, const std::vector<Eigen::Vector2f>& rays, int w, int r)
      : depth_(depth), rays_(rays), w_(w), r_(r) {
    for (auto& c : col_) c.assign(std::size_t(w), 0.0);
  }
  /// The windows centred on row `y` (its rows y - r .. y + r in the image), summed afresh.
  void start(int y) {
    for (auto& c : col_) std::fill(c.begin(), c.end(), 0.0);
    for (int k = y - r_; k <= y + r_; ++k) slide(-1, k);
    y_ = y;
  }
  /// To the windows centred on the next row (whose last row is in the image).
  void down() {
    slide(y_ - r_, y_ + r_ + 1);
    ++y_;
  }
  /// The current row's windows centred on columns [r, w - r), into out[u].
  void row(Sums* out) const {
    Sums acc;
    for (int u = 0; u < 2 * r_ + 1; ++u) acc += column(u);
    out[r_] = acc;
    for (int u = r_ + 1; u < w_ - r_; ++u) {
      acc += column(u + r_);
      acc -= column(u - r_ - 1);
      out[u] = acc;
    }
  }

 private:
  Sums column(int u) const {
    return {col_[0][u], col_[1][u], col_[2][u], col_[3][u], col_[4][u],
            col_[5][u], col_[6][u], col_[7][u], col_[8][u], col_[9][u]};
  }
  /// Takes row `out` off the columns' sums (none: -1) and adds row `in`.
  void slide(int out, int in) {
    const bool take = out >= 0;
    const float* __restrict d_in = depth_.data() + std::size_t(in) * w_;
    const float* __restrict d_out = take ? depth_.data() + std::size_t(out) * w_ : d_in;
    // The rays as x, y pairs of floats (Eigen::Vector2f is two packed floats).
    const float* __restrict r_in = rays_[std::size_t(in) * w_].data();
    const float* __restrict r_out = rays_[std::size_t(take ? out : in) * w_].data();
    const double keep = take ? 1.0 : 0.0;  // without a row to take off, it takes off nothing
    double* __restrict c = col_[0].data();
    double* __restrict sx = col_[1].data();
    double* __restrict sy = col_[2].data();
    double* __restrict sz = col_[3].data();
    double* __restrict zz = col_[4].data();
    double* __restrict xx = col_[5].data();
    double* __restrict xy = col_[6].data();
    double* __restrict xz = col_[7].data();
    double* __restrict yy = col_[8].data();
    double* __restrict yz = col_[9].data();
    int u = 0;
    // Two pixels at a time (SSE2, which every x86-64 has): the same operations as the scalar
    // loop below, lane by lane, so the same sums to the bit.
    const __m128d one = _mm_set1_pd(1.0), zero = _mm_setzero_pd(), keep2 = _mm_set1_pd(keep);
    const auto pair = [](const float* p) { return _mm_cvtps_pd(_mm_castpd_ps(_mm_load_sd(reinterpret_cast<const double*>(p)))); };
    const auto add = [](double* a, __m128d in, __m128d out) {
      _mm_storeu_pd(a, _mm_add_pd(_mm_loadu_pd(a), _mm_sub_pd(in, out)));
    };
    for (; u + 2 <= w_; u += 2) {
      const __m128 ri = _mm_loadu_ps(r_in + 2 * u), ro = _mm_loadu_ps(r_out + 2 * u);  // x0 y0 x1 y1
      const __m128d zi = pair(d_in + u), zo = _mm_mul_pd(keep2, pair(d_out + u));
      const __m128d xi = _mm_mul_pd(_mm_cvtps_pd(_mm_shuffle_ps(ri, ri, _MM_SHUFFLE(2, 0, 2, 0))), zi);
      const __m128d yi = _mm_mul_pd(_mm_cvtps_pd(_mm_shuffle_ps(ri, ri, _MM_SHUFFLE(3, 1, 3, 1))), zi);
      const __m128d xo = _mm_mul_pd(_mm_cvtps_pd(_mm_shuffle_ps(ro, ro, _MM_SHUFFLE(2, 0, 2, 0))), zo);
      const __m128d yo = _mm_mul_pd(_mm_cvtps_pd(_mm_shuffle_ps(ro, ro, _MM_SHUFFLE(3, 1, 3, 1))), zo);
      add(c + u, _mm_and_pd(_mm_cmpgt_pd(zi, zero), one), _mm_and_pd(_mm_cmpgt_pd(zo, zero), one));
      add(sx + u, xi, xo), add(sy + u, yi, yo), add(sz + u, zi, zo);
      add(zz + u, _mm_mul_pd(zi, zi), _mm_mul_pd(zo, zo));
      add(xx + u, _mm_mul_pd(xi, xi), _mm_mul_pd(xo, xo)), add(xy + u, _mm_mul_pd(xi, yi), _mm_mul_pd(xo, yo));
      add(xz + u, _mm_mul_pd(xi, zi), _mm_mul_pd(xo, zo));
      add(yy + u, _mm_mul_pd(yi, yi), _mm_mul_pd(yo, yo)), add(yz + u, _mm_mul_pd(yi, zi), _mm_mul_pd(yo, zo));
    }
    for (; u < w_; ++u) {
      // An invalid pixel's depth is 0: every term but the count vanishes.
      const double zi = d_in[u], xi = double(r_in[2 * u]) * zi, yi = double(r_in[2 * u + 1]) * zi;
      const double zo = keep * d_out[u], xo = double(r_out[2 * u]) * zo, yo = double(r_out[2 * u + 1]) * zo;
      c[u] += (zi > 0.0 ? 1.0 : 0.0) - (zo > 0.0 ? 1.0 : 0.0);
      sx[u] += xi - xo, sy[u] += yi - yo, sz[u] += zi - zo, zz[u] += zi * zi - zo * zo;
      xx[u] += xi * xi - xo * xo, xy[u] += xi * yi - xo * yo, xz[u] += xi * zi - xo * zo;
      yy[u] += yi * yi - yo * yo, yz[u] += yi * zi - yo * zo;
    }
  }
  const std::vector<float>& depth_;
  const std::vector<Eigen::Vector2f>& rays_;
  const int w_, r_;
  int y_ = 0;
  std::array<std::vector<double>, 10> col_;
};

/// A pixel's own window: its sums and mean point.
struct OwnWindow {
  const Sums& sums;
  const Eigen::Vector3d& mean;
};

/// For each pixel whose four neighbours `radius` pixels away (left, right, up, down) have
/// windows of that radius which lie in the image, are complete and are edge-free (depth spread
/// within `max_var`): visit(u, v, (right - left) x (down - up) of those windows' means, own),
/// `own` the pixel's own window where it passes the same test, else null. Bands of rows are
/// summed independently, each from its own first row: the result does not depend on the
/// thread count.
template <typename Visit>
void forEachWindowNormal(const std::vector<float>& depth, const std::vector<Eigen::Vector2f>& rays, int w, int h,
                         int radius, double max_var, Visit&& visit) {
  constexpr int kBand = 64;
  const int slots = 2 * radius + 1;  // window rows kept: a normal's up .. down
  tbb::parallel_for(0, (h + kBand - 1) / kBand, [&](int band) {
    const int v0 = band * kBand, v1 = std::min(h, v0 + kBand);
    // Window rows [y0, y1): centred on rows whose windows lie in the image, from the first
    // row's up neighbour to the last's down one.
    const int y0 = std::max(radius, v0 - radius), y1 = std::min(h - radius, v1 + radius);
    if (y0 >= y1 || w <= 2 * radius) return;
    std::vector<Sums> sums(std::size_t(slots) * w);
    std::vector<Eigen::Vector3d> mean(std::size_t(slots) * w);
    std::vector<unsigned char> ok(std::size_t(slots) * w, 0);  // columns without a window stay 0
    // Only complete windows are kept: every one has n_window points.
    const int n_window = (2 * radius + 1) * (2 * radius + 1);
    const double inv_n = 1.0 / n_window;
    SlidingWindows windows(depth, rays, w, radius);
    for (int y = y0; y < y1; ++y) {
      if (y == y0)
        windows.start(y);
      else
        windows.down();
      const std::size_t at = std::size_t(y % slots) * w;
      windows.row(&sums[at]);
      for (int u = radius; u < w - radius; ++u) {
        const Sums& s = sums[at + u];
        ok[at + u] = 0;
        if (s.c < n_window) continue;
        const double mz = s.z * inv_n;
        if (s.zz * inv_n - mz * mz > max_var) continue;
        mean[at + u] = {s.x * inv_n, s.y * inv_n, mz};
        ok[at + u] = 1;
      }
      // This window row is the down neighbour of row v's pixels.
      const int v = y - radius;
      if (v < v0 || v - radius < y0) continue;
      const std::size_t up = std::size_t((v - radius) % slots) * w, mid = std::size_t(v % slots) * w;
      for (int u = radius; u < w - radius; ++u) {
        if (!ok[mid + u - radius] || !ok[mid + u + radius] || !ok[up + u] || !ok[at + u]) continue;
        const Eigen::Vector3d nrm = (mean[mid + u + radius] - mean[mid + u - radius]).cross(mean[at + u] - mean[up + u]);
        if (ok[mid + u]) {
          const OwnWindow own{sums[mid + u], mean[mid + u]};
          visit(u, v, nrm, &own);
        } else {
          visit(u, v, nrm, static_cast<const OwnWindow*>(nullptr));
        }
      }
    }
  });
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
  cloud.points.resize(n);  // left unset by Eigen: the pass below writes every one
  cloud.normals.assign(n, Eigen::Vector3f::Zero());
  cloud.valid.assign(n, 0);
  cloud.has_normal.assign(n, 0);
  cloud.edge_normal.assign(n, 0);
  cloud.planar.assign(n, 0);

  CV_Assert(w == camera.width && h == camera.height);
  const auto rays = sharedPixelRays(camera);
  // Rows (and the windows' bands of rows) are independent: the result does not depend on the
  // thread count.
  auto rows = [&](auto&& body) {
    tbb::parallel_for(tbb::blocked_range<int>(0, h, 16), [&](const tbb::blocked_range<int>& range) {
      for (int v = range.begin(); v != range.end(); ++v) body(v);
    });
  };
  // The depths the windows sum: 0 where invalid.
  std::vector<float> depth(n, 0.0f);
  rows([&](int v) {
    const float* row = depth_m.ptr<float>(v);
    for (int u = 0; u < w; ++u) {
      const float d = row[u];
      const int i = v * w + u;
      if (!(d > 0.0f) || !std::isfinite(d)) {
        cloud.points[i].setZero();
        continue;
      }
      const Eigen::Vector2f& ray = (*rays)[i];
      // In float: the exact product of two floats rounded once, as through double.
      cloud.points[i] = Eigen::Vector3f(ray.x() * d, ray.y() * d, d);
      cloud.valid[i] = 1;
      depth[i] = d;
    }
  });
  if (options.plane_points) cloud.plane_points.assign(n, Eigen::Vector3f::Zero());
  const int r = options.window_radius_px;
  const double max_var = options.max_depth_std_m * options.max_depth_std_m;
  const double max_spread = options.max_plane_residual_m * options.max_plane_residual_m;
  // Normal: the cross product of the differences of the window means r pixels to each side;
  // planar where the pixel's own window lies within max_plane_residual_m of its plane.
  forEachWindowNormal(depth, *rays, w, h, r, max_var,
                      [&](int u, int v, Eigen::Vector3d nrm, const OwnWindow* own) {
                        const int i = v * w + u;
                        if (!cloud.valid[i]) return;
                        const double len = nrm.norm();
                        if (len < 1e-12) return;
                        nrm *= 1.0 / len;
                        if (nrm.dot(cloud.points[i].cast<double>()) > 0) nrm = -nrm;
                        cloud.normals[i] = nrm.cast<float>();
                        cloud.has_normal[i] = 1;
                        if (own) cloud.planar[i] = spreadAlong(own->sums, own->mean, nrm) <= max_spread;
                        if (cloud.planar[i] && !cloud.plane_points.empty()) {
                          // The ray through the pixel meets the window's plane (n . x = n . mean)
                          // at depth n . mean / n . ray; the normal faces the camera, so n . ray
                          // is negative, the further from 0 the less the window is seen edge-on.
                          const Eigen::Vector2f& ray = (*rays)[i];
                          const Eigen::Vector3d d(ray.x(), ray.y(), 1.0);
                          cloud.plane_points[i] = (d * (nrm.dot(own->mean) / nrm.dot(d))).cast<float>();
                        }
                      });
  // Near edges, the smaller windows: the same differences and test, kept only where the
  // pixel's own small window lies on one surface (mixed pixels between two, the edge itself,
  // scatter off its plane).
  if (const int e = options.edge_radius_px; e > 0 && e < r) {
    forEachWindowNormal(depth, *rays, w, h, e, max_var,
                        [&](int u, int v, Eigen::Vector3d nrm, const OwnWindow* own) {
                          const int i = v * w + u;
                          if (!cloud.valid[i] || cloud.has_normal[i] || !own) return;
                          const double len = nrm.norm();
                          if (len < 1e-12) return;
                          nrm *= 1.0 / len;
                          if (spreadAlong(own->sums, own->mean, nrm) > max_spread) return;
                          if (nrm.dot(cloud.points[i].cast<double>()) > 0) nrm = -nrm;
                          cloud.normals[i] = nrm.cast<float>();
                          cloud.edge_normal[i] = 1;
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
