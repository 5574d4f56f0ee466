#include "core/OrganizedCloud.hpp"

#include "core/CpuFeatures.hpp"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <immintrin.h>

#include <array>
#include <cmath>
#include <cstring>
#include <limits>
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

/// Rows a band of the window pass holds (both paths: a band's sums start afresh at its first row,
/// so the band decides the bits).
constexpr int kBand = 64;

/// For each pixel whose four neighbours `radius` pixels away (left, right, up, down) have
/// windows of that radius which lie in the image, are complete and are edge-free (depth spread
/// within `max_var`): visit(u, v, (right - left) x (down - up) of those windows' means, own),
/// `own` the pixel's own window where it passes the same test, else null. Bands of rows are
/// summed independently, each from its own first row: the result does not depend on the
/// thread count.
template <typename Visit>
void forEachWindowNormal(const std::vector<float>& depth, const std::vector<Eigen::Vector2f>& rays, int w, int h,
                         int radius, double max_var, Visit&& visit) {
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

#if defined(__x86_64__) && defined(__GNUC__)
#define SCANBENCH_ORGANIZED_CLOUD_AVX2 1

/// What the AVX2 window pass reads and writes.
struct WindowPass {
  const std::vector<float>& depth;
  const std::vector<Eigen::Vector2f>& rays;
  int w, h, r;
  double max_var, max_spread;
  bool plane_points;  ///< also OrganizedCloud::plane_points (sized by the caller)
  OrganizedCloud& cloud;
};

/// Column sums of 4 lanes (10 sums of w columns each, lane j at [4 u + j]) take off the image
/// rows at `out` (when `take`) and add those at `in`: SlidingWindows::slide lane by lane.
__attribute__((target("avx2"))) void slideAvx2(double* col, const float* in_z, const float* in_x, const float* in_y,
                                               int w, std::size_t in, std::size_t out, bool take) {
  const std::size_t W = std::size_t(w);
  const __m256d one = _mm256_set1_pd(1.0), zero = _mm256_setzero_pd();
  const __m256d keep = take ? one : zero;
  for (int u = 0; u < w; ++u) {
    const std::size_t a = 4 * std::size_t(u);
    const __m256d zi = _mm256_cvtps_pd(_mm_loadu_ps(&in_z[in + a]));
    const __m256d xi = _mm256_mul_pd(_mm256_cvtps_pd(_mm_loadu_ps(&in_x[in + a])), zi);
    const __m256d yi = _mm256_mul_pd(_mm256_cvtps_pd(_mm_loadu_ps(&in_y[in + a])), zi);
    const __m256d zo = _mm256_mul_pd(keep, _mm256_cvtps_pd(_mm_loadu_ps(&in_z[out + a])));
    const __m256d xo = _mm256_mul_pd(_mm256_cvtps_pd(_mm_loadu_ps(&in_x[out + a])), zo);
    const __m256d yo = _mm256_mul_pd(_mm256_cvtps_pd(_mm_loadu_ps(&in_y[out + a])), zo);
    const __m256d d[10] = {
        _mm256_sub_pd(_mm256_and_pd(_mm256_cmp_pd(zi, zero, _CMP_GT_OQ), one),
                      _mm256_and_pd(_mm256_cmp_pd(zo, zero, _CMP_GT_OQ), one)),
        _mm256_sub_pd(xi, xo), _mm256_sub_pd(yi, yo), _mm256_sub_pd(zi, zo),
        _mm256_sub_pd(_mm256_mul_pd(zi, zi), _mm256_mul_pd(zo, zo)),
        _mm256_sub_pd(_mm256_mul_pd(xi, xi), _mm256_mul_pd(xo, xo)),
        _mm256_sub_pd(_mm256_mul_pd(xi, yi), _mm256_mul_pd(xo, yo)),
        _mm256_sub_pd(_mm256_mul_pd(xi, zi), _mm256_mul_pd(xo, zo)),
        _mm256_sub_pd(_mm256_mul_pd(yi, yi), _mm256_mul_pd(yo, yo)),
        _mm256_sub_pd(_mm256_mul_pd(yi, zi), _mm256_mul_pd(yo, zo))};
    for (int k = 0; k < 10; ++k) {
      double* c = &col[k * 4 * W + a];
      _mm256_storeu_pd(c, _mm256_add_pd(_mm256_loadu_pd(c), d[k]));
    }
  }
}

/// The window pass of makeOrganizedCloud (normals, has_normal, planar) for the four bands
/// 4 g .. 4 g + 3, one in each lane of the AVX2 registers: each lane does what
/// forEachWindowNormal and the visit do for its band, the same operations in the same order
/// (no FMA: this target has none), so the same bits. Every array below holds 4 lanes per
/// column, lane j at [4 u + j].
__attribute__((target("avx2"))) void windowGroupAvx2(const WindowPass& p, int g) {
  const int w = p.w, h = p.h, r = p.r;
  const int bands = (h + kBand - 1) / kBand;
  int y0[4], rows[4], t_max = 0;  // each lane's first window row and its count
  for (int j = 0; j < 4; ++j) {
    const int b = 4 * g + j;
    y0[j] = 0, rows[j] = 0;
    if (b >= bands || w <= 2 * r) continue;
    const int v0 = b * kBand, v1 = std::min(h, v0 + kBand);
    y0[j] = std::max(r, v0 - r);
    rows[j] = std::max(0, std::min(h - r, v1 + r) - y0[j]);
    t_max = std::max(t_max, rows[j]);
  }
  if (t_max == 0) return;
  const std::size_t W = std::size_t(w);
  // Image rows in: lane j's row q is image row y0[j] - r + q (window row t takes in row t + 2r
  // and lets go of row t - 1; a pixel of window row t's normals lies on row t). A ring of them.
  const int ring = 2 * r + 2;
  std::vector<float> in_z(ring * 4 * W), in_x(ring * 4 * W), in_y(ring * 4 * W);
  std::vector<int> in_row(ring, -1);
  const auto load = [&](int q) {
    const std::size_t at = std::size_t(q % ring) * 4 * W;
    if (in_row[q % ring] == q) return at;
    in_row[q % ring] = q;
    // The four lanes' rows (none: zeros), four columns at a time transposed into the lanes
    // (SSE, which the lambda may use: it does not inherit the function's target).
    const float* z[4];
    const float* xy[4];
    for (int j = 0; j < 4; ++j) {
      const bool live = rows[j] > 0 && q < rows[j] + 2 * r;
      const std::size_t row = live ? std::size_t(y0[j] - r + q) * W : 0;
      z[j] = live ? p.depth.data() + row : nullptr;
      xy[j] = live ? p.rays[row].data() : nullptr;
    }
    int u = 0;
    for (; u + 4 <= w; u += 4) {
      __m128 zz[4], xx[4], yy[4];
      for (int j = 0; j < 4; ++j) {
        if (!z[j]) {
          zz[j] = xx[j] = yy[j] = _mm_setzero_ps();
          continue;
        }
        zz[j] = _mm_loadu_ps(z[j] + u);
        const __m128 a = _mm_loadu_ps(xy[j] + 2 * u), b = _mm_loadu_ps(xy[j] + 2 * u + 4);
        xx[j] = _mm_shuffle_ps(a, b, _MM_SHUFFLE(2, 0, 2, 0));
        yy[j] = _mm_shuffle_ps(a, b, _MM_SHUFFLE(3, 1, 3, 1));
      }
      _MM_TRANSPOSE4_PS(zz[0], zz[1], zz[2], zz[3]);
      _MM_TRANSPOSE4_PS(xx[0], xx[1], xx[2], xx[3]);
      _MM_TRANSPOSE4_PS(yy[0], yy[1], yy[2], yy[3]);
      for (int k = 0; k < 4; ++k) {
        _mm_storeu_ps(&in_z[at + 4 * (u + k)], zz[k]);
        _mm_storeu_ps(&in_x[at + 4 * (u + k)], xx[k]);
        _mm_storeu_ps(&in_y[at + 4 * (u + k)], yy[k]);
      }
    }
    for (; u < w; ++u)
      for (int j = 0; j < 4; ++j) {
        in_z[at + 4 * u + j] = z[j] ? z[j][u] : 0.0f;
        in_x[at + 4 * u + j] = z[j] ? xy[j][2 * u] : 0.0f;
        in_y[at + 4 * u + j] = z[j] ? xy[j][2 * u + 1] : 0.0f;
      }
    return at;
  };
  // Column sums (count, x, y, z, zz, xx, xy, xz, yy, yz), and per window row kept: whether the
  // window passed, its mean, and its covariance (xx, yy, zz, xy, xz, yz) for the planarity test.
  std::vector<double> col(10 * 4 * W, 0.0);
  const int slots = 2 * r + 1, cov_slots = r + 1;
  std::vector<double> ok(slots * 4 * W, 0.0), mean(slots * 3 * 4 * W, 0.0), cov(cov_slots * 6 * 4 * W, 0.0);
  const int n_window = (2 * r + 1) * (2 * r + 1);
  const __m256d inv_n = _mm256_set1_pd(1.0 / n_window), n_win = _mm256_set1_pd(n_window);
  const __m256d one = _mm256_set1_pd(1.0), zero = _mm256_setzero_pd(), max_var = _mm256_set1_pd(p.max_var);
  const __m256d max_spread = _mm256_set1_pd(p.max_spread), tiny = _mm256_set1_pd(1e-12);
  const __m256d sign = _mm256_set1_pd(-0.0), two = _mm256_set1_pd(2.0);
  for (int t = 0; t < t_max; ++t) {
    if (t == 0) {
      for (int q = 0; q <= 2 * r; ++q) {
        const std::size_t at = load(q);
        slideAvx2(col.data(), in_z.data(), in_x.data(), in_y.data(), w, at, at, false);
      }
    } else {
      const std::size_t out = load(t - 1), in = load(t + 2 * r);
      slideAvx2(col.data(), in_z.data(), in_x.data(), in_y.data(), w, in, out, true);
    }
    // The row's windows, slid along it: the scalar pass's Sums, lane by lane.
    const std::size_t at_ok = std::size_t(t % slots) * 4 * W, at_mean = std::size_t(t % slots) * 3 * 4 * W;
    const std::size_t at_cov = std::size_t(t % cov_slots) * 6 * 4 * W;
    __m256d acc[10];
    for (auto& a : acc) a = zero;
#define SCANBENCH_COLUMN(k, u) _mm256_loadu_pd(&col[(k) * 4 * W + 4 * std::size_t(u)])
    for (int u = 0; u < w; ++u) {  // the column entering the window
      if (u <= 2 * r) {
        for (int k = 0; k < 10; ++k) acc[k] = _mm256_add_pd(acc[k], SCANBENCH_COLUMN(k, u));
        if (u < 2 * r) continue;
      }
      const int c = u <= 2 * r ? r : u - r;  // the window's centre
      if (u > 2 * r)
        for (int k = 0; k < 10; ++k) acc[k] = _mm256_sub_pd(_mm256_add_pd(acc[k], SCANBENCH_COLUMN(k, u)), SCANBENCH_COLUMN(k, c - r - 1));
      const std::size_t a = 4 * std::size_t(c);
      const __m256d mz = _mm256_mul_pd(acc[3], inv_n);
      const __m256d var = _mm256_sub_pd(_mm256_mul_pd(acc[4], inv_n), _mm256_mul_pd(mz, mz));
      const __m256d pass = _mm256_and_pd(_mm256_cmp_pd(acc[0], n_win, _CMP_GE_OQ), _mm256_cmp_pd(var, max_var, _CMP_LE_OQ));
      _mm256_storeu_pd(&ok[at_ok + a], pass);
      const __m256d mx = _mm256_mul_pd(acc[1], inv_n), my = _mm256_mul_pd(acc[2], inv_n);
      _mm256_storeu_pd(&mean[at_mean + a], mx);
      _mm256_storeu_pd(&mean[at_mean + 4 * W + a], my);
      _mm256_storeu_pd(&mean[at_mean + 8 * W + a], mz);
      // spreadAlong's covariance: inv_c = 1 / s.c is inv_n where the window passed.
      const __m256d cv[6] = {_mm256_sub_pd(_mm256_mul_pd(acc[5], inv_n), _mm256_mul_pd(mx, mx)),
                             _mm256_sub_pd(_mm256_mul_pd(acc[8], inv_n), _mm256_mul_pd(my, my)),
                             _mm256_sub_pd(_mm256_mul_pd(acc[4], inv_n), _mm256_mul_pd(mz, mz)),
                             _mm256_sub_pd(_mm256_mul_pd(acc[6], inv_n), _mm256_mul_pd(mx, my)),
                             _mm256_sub_pd(_mm256_mul_pd(acc[7], inv_n), _mm256_mul_pd(mx, mz)),
                             _mm256_sub_pd(_mm256_mul_pd(acc[9], inv_n), _mm256_mul_pd(my, mz))};
      for (int k = 0; k < 6; ++k) _mm256_storeu_pd(&cov[at_cov + k * 4 * W + a], cv[k]);
    }
    // Window row t is the down neighbour of the pixels on row t - r (image row y0 + t - r).
    if (t < 2 * r) continue;
    const int tv = t - r;
    const std::size_t up_ok = std::size_t((t - 2 * r) % slots) * 4 * W, mid_ok = std::size_t(tv % slots) * 4 * W;
    const std::size_t up_mean = std::size_t((t - 2 * r) % slots) * 3 * 4 * W, mid_mean = std::size_t(tv % slots) * 3 * 4 * W;
    const std::size_t mid_cov = std::size_t(tv % cov_slots) * 6 * 4 * W;
    const std::size_t pix = load(t);  // image row y0 + t - r: lane j's row q = t
    double live_d[4];
    for (int j = 0; j < 4; ++j) live_d[j] = t < rows[j] ? 1.0 : 0.0;
    const __m256d live = _mm256_cmp_pd(_mm256_loadu_pd(live_d), zero, _CMP_GT_OQ);
#define SCANBENCH_MEAN(base, k, u) _mm256_loadu_pd(&mean[(base) + (k) * 4 * W + 4 * std::size_t(u)])
    for (int u = 2 * r; u < w - 2 * r; ++u) {
      const std::size_t a = 4 * std::size_t(u);
      const __m128 z4 = _mm_loadu_ps(&in_z[pix + a]);
      const __m256d z = _mm256_cvtps_pd(z4);
      __m256d m = _mm256_and_pd(_mm256_and_pd(_mm256_loadu_pd(&ok[mid_ok + a - 4 * r]), _mm256_loadu_pd(&ok[mid_ok + a + 4 * r])),
                                _mm256_and_pd(_mm256_loadu_pd(&ok[up_ok + a]), _mm256_loadu_pd(&ok[at_ok + a])));
      m = _mm256_and_pd(_mm256_and_pd(m, live), _mm256_cmp_pd(z, zero, _CMP_GT_OQ));
      if (_mm256_movemask_pd(m) == 0) continue;
      // (right - left) x (down - up) of the neighbours' means.
      const __m256d ax = _mm256_sub_pd(SCANBENCH_MEAN(mid_mean, 0, u + r), SCANBENCH_MEAN(mid_mean, 0, u - r));
      const __m256d ay = _mm256_sub_pd(SCANBENCH_MEAN(mid_mean, 1, u + r), SCANBENCH_MEAN(mid_mean, 1, u - r));
      const __m256d az = _mm256_sub_pd(SCANBENCH_MEAN(mid_mean, 2, u + r), SCANBENCH_MEAN(mid_mean, 2, u - r));
      const __m256d bx = _mm256_sub_pd(SCANBENCH_MEAN(at_mean, 0, u), SCANBENCH_MEAN(up_mean, 0, u));
      const __m256d by = _mm256_sub_pd(SCANBENCH_MEAN(at_mean, 1, u), SCANBENCH_MEAN(up_mean, 1, u));
      const __m256d bz = _mm256_sub_pd(SCANBENCH_MEAN(at_mean, 2, u), SCANBENCH_MEAN(up_mean, 2, u));
      __m256d nx = _mm256_sub_pd(_mm256_mul_pd(ay, bz), _mm256_mul_pd(az, by));
      __m256d ny = _mm256_sub_pd(_mm256_mul_pd(az, bx), _mm256_mul_pd(ax, bz));
      __m256d nz = _mm256_sub_pd(_mm256_mul_pd(ax, by), _mm256_mul_pd(ay, bx));
      // Eigen's norm and dot of three: (x x + y y) + z z.
      const __m256d len = _mm256_sqrt_pd(_mm256_add_pd(_mm256_add_pd(_mm256_mul_pd(nx, nx), _mm256_mul_pd(ny, ny)), _mm256_mul_pd(nz, nz)));
      m = _mm256_and_pd(m, _mm256_cmp_pd(len, tiny, _CMP_GE_OQ));
      if (_mm256_movemask_pd(m) == 0) continue;
      const __m256d inv = _mm256_div_pd(one, len);
      nx = _mm256_mul_pd(nx, inv), ny = _mm256_mul_pd(ny, inv), nz = _mm256_mul_pd(nz, inv);
      // Facing the camera: the point as the cloud holds it (float products), in double.
      const __m256d px = _mm256_cvtps_pd(_mm_mul_ps(_mm_loadu_ps(&in_x[pix + a]), z4));
      const __m256d py = _mm256_cvtps_pd(_mm_mul_ps(_mm_loadu_ps(&in_y[pix + a]), z4));
      const __m256d dot = _mm256_add_pd(_mm256_add_pd(_mm256_mul_pd(nx, px), _mm256_mul_pd(ny, py)), _mm256_mul_pd(nz, z));
      const __m256d flip = _mm256_and_pd(_mm256_cmp_pd(dot, zero, _CMP_GT_OQ), sign);
      nx = _mm256_xor_pd(nx, flip), ny = _mm256_xor_pd(ny, flip), nz = _mm256_xor_pd(nz, flip);
      // Planar: spreadAlong's sum, in its order, where the pixel's own window passed.
#define SCANBENCH_COV(k) _mm256_loadu_pd(&cov[mid_cov + (k) * 4 * W + a])
      const __m256d spread = _mm256_add_pd(
          _mm256_add_pd(_mm256_add_pd(_mm256_mul_pd(_mm256_mul_pd(nx, nx), SCANBENCH_COV(0)), _mm256_mul_pd(_mm256_mul_pd(ny, ny), SCANBENCH_COV(1))),
                        _mm256_mul_pd(_mm256_mul_pd(nz, nz), SCANBENCH_COV(2))),
          _mm256_mul_pd(two, _mm256_add_pd(_mm256_add_pd(_mm256_mul_pd(_mm256_mul_pd(nx, ny), SCANBENCH_COV(3)),
                                                         _mm256_mul_pd(_mm256_mul_pd(nx, nz), SCANBENCH_COV(4))),
                                           _mm256_mul_pd(_mm256_mul_pd(ny, nz), SCANBENCH_COV(5)))));
      const __m256d planar = _mm256_and_pd(_mm256_loadu_pd(&ok[mid_ok + a]), _mm256_cmp_pd(spread, max_spread, _CMP_LE_OQ));
      alignas(16) float fx[4], fy[4], fz[4];
      _mm_store_ps(fx, _mm256_cvtpd_ps(nx));
      _mm_store_ps(fy, _mm256_cvtpd_ps(ny));
      _mm_store_ps(fz, _mm256_cvtpd_ps(nz));
      const int write = _mm256_movemask_pd(m), flat = _mm256_movemask_pd(planar);
      alignas(16) float qx[4], qy[4], qz[4];
      if (p.plane_points && (write & flat)) {
        // Where the ray (x, y, 1) meets the window's plane: (n . mean) / (n . ray) along it.
        const __m256d rx = _mm256_cvtps_pd(_mm_loadu_ps(&in_x[pix + a])), ry = _mm256_cvtps_pd(_mm_loadu_ps(&in_y[pix + a]));
        const __m256d nm = _mm256_add_pd(_mm256_add_pd(_mm256_mul_pd(nx, SCANBENCH_MEAN(mid_mean, 0, u)),
                                                       _mm256_mul_pd(ny, SCANBENCH_MEAN(mid_mean, 1, u))),
                                         _mm256_mul_pd(nz, SCANBENCH_MEAN(mid_mean, 2, u)));
        const __m256d nr = _mm256_add_pd(_mm256_add_pd(_mm256_mul_pd(nx, rx), _mm256_mul_pd(ny, ry)), _mm256_mul_pd(nz, one));
        const __m256d along = _mm256_div_pd(nm, nr);
        _mm_store_ps(qx, _mm256_cvtpd_ps(_mm256_mul_pd(rx, along)));
        _mm_store_ps(qy, _mm256_cvtpd_ps(_mm256_mul_pd(ry, along)));
        _mm_store_ps(qz, _mm256_cvtpd_ps(_mm256_mul_pd(one, along)));
      }
      for (int j = 0; j < 4; ++j) {
        if (!(write >> j & 1)) continue;
        const std::size_t i = std::size_t(y0[j] + tv) * W + std::size_t(u);
        p.cloud.normals[i] = Eigen::Vector3f(fx[j], fy[j], fz[j]);
        p.cloud.has_normal[i] = 1;
        p.cloud.planar[i] = (flat >> j) & 1;
        if (p.plane_points && (flat >> j & 1)) p.cloud.plane_points[i] = Eigen::Vector3f(qx[j], qy[j], qz[j]);
      }
    }
  }
#undef SCANBENCH_COLUMN
#undef SCANBENCH_MEAN
#undef SCANBENCH_COV
}
#endif
}  // namespace

namespace {

/// makeOrganizedCloud's work: `rays` are each pixel's (x/z, y/z).
OrganizedCloud makeOrganizedCloudFromRays(const cv::Mat& depth_m, const PinholeCamera& camera,
                                          const NormalOptions& options,
                                          const std::shared_ptr<const std::vector<Eigen::Vector2f>>& rays) {
  const int w = depth_m.cols, h = depth_m.rows;
  OrganizedCloud cloud;
  cloud.width = w;
  cloud.height = h;
  const std::size_t n = static_cast<std::size_t>(w) * h;
  cloud.points.resize(n);  // left unset by Eigen: the pass below writes every one
  cloud.normals.resize(n);  // zeroed by the pass below, pixel by pixel
  cloud.valid.assign(n, 0);
  cloud.has_normal.assign(n, 0);
  cloud.edge_normal.assign(n, 0);
  cloud.planar.assign(n, 0);

  CV_Assert(w == camera.width && h == camera.height && rays->size() == std::size_t(w) * h);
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
    const std::size_t i0 = std::size_t(v) * w;
    float* points = cloud.points[i0].data();
    float* normals = cloud.normals[i0].data();
    const float* ray = (*rays)[i0].data();
    int u = 0;
    // Four pixels at a time (SSE2): the same products and zeros as the loop below. Each
    // pixel's point is stored as four floats, the fourth overwritten by the next pixel's x, so
    // the row's last four are left to the loop below (a row's end is another thread's start).
    const __m128 zero = _mm_setzero_ps(), inf = _mm_set1_ps(std::numeric_limits<float>::infinity());
    for (; options.simd && u + 4 < w; u += 4) {
      const __m128 d = _mm_loadu_ps(row + u);
      const __m128 ok = _mm_and_ps(_mm_cmpgt_ps(d, zero), _mm_cmplt_ps(d, inf));  // positive, finite
      const __m128 ra = _mm_loadu_ps(ray + 2 * u), rb = _mm_loadu_ps(ray + 2 * u + 4);  // x0 y0 x1 y1, x2 y2 x3 y3
      const __m128 px = _mm_and_ps(_mm_mul_ps(_mm_shuffle_ps(ra, rb, _MM_SHUFFLE(2, 0, 2, 0)), d), ok);
      const __m128 py = _mm_and_ps(_mm_mul_ps(_mm_shuffle_ps(ra, rb, _MM_SHUFFLE(3, 1, 3, 1)), d), ok);
      const __m128 pz = _mm_and_ps(d, ok);
      const __m128 lo = _mm_unpacklo_ps(px, py), hi = _mm_unpackhi_ps(px, py);  // x0 y0 x1 y1, x2 y2 x3 y3
      float* q = points + 3 * u;
      _mm_storeu_ps(q, _mm_movelh_ps(lo, _mm_shuffle_ps(pz, pz, _MM_SHUFFLE(0, 0, 0, 0))));
      _mm_storeu_ps(q + 3, _mm_movehl_ps(_mm_shuffle_ps(pz, pz, _MM_SHUFFLE(1, 1, 1, 1)), lo));
      _mm_storeu_ps(q + 6, _mm_movelh_ps(hi, _mm_shuffle_ps(pz, pz, _MM_SHUFFLE(2, 2, 2, 2))));
      _mm_storeu_ps(q + 9, _mm_movehl_ps(_mm_shuffle_ps(pz, pz, _MM_SHUFFLE(3, 3, 3, 3)), hi));
      _mm_storeu_ps(depth.data() + i0 + u, pz);
      const int m = _mm_movemask_ps(ok);
      for (int k = 0; k < 4; ++k) cloud.valid[i0 + u + k] = (m >> k) & 1;
      _mm_storeu_ps(normals + 3 * u, zero);
      _mm_storeu_ps(normals + 3 * u + 4, zero);
      _mm_storeu_ps(normals + 3 * u + 8, zero);
    }
    for (; u < w; ++u) {
      const float d = row[u];
      const std::size_t i = i0 + u;
      cloud.normals[i].setZero();
      if (!(d > 0.0f) || !std::isfinite(d)) {
        cloud.points[i].setZero();
        continue;
      }
      const Eigen::Vector2f& r = (*rays)[i];
      // In float: the exact product of two floats rounded once, as through double.
      cloud.points[i] = Eigen::Vector3f(r.x() * d, r.y() * d, d);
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
#ifdef SCANBENCH_ORGANIZED_CLOUD_AVX2
  // The same bits four bands at a time.
  if (options.simd && cpuHasAvx2()) {
    const WindowPass pass{depth, *rays, w, h, r, max_var, max_spread, options.plane_points, cloud};
    const int groups = ((h + kBand - 1) / kBand + 3) / 4;
    tbb::parallel_for(0, groups, [&](int g) { windowGroupAvx2(pass, g); });
  } else
#endif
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

}  // namespace

PinholeCamera cloudCamera(const PinholeCamera& camera, const NormalOptions& options) {
  return options.undistorted_grid ? camera.undistorted() : camera;
}

namespace {

/// `image`'s raw pixels on `grid` (zero where none).
cv::Mat gatherToGrid(const cv::Mat& image, const UndistortedGrid& grid) {
  CV_Assert(image.isContinuous() && image.total() == grid.raw_pixel.size());
  cv::Mat out(image.size(), image.type(), cv::Scalar::all(0));
  const std::size_t bytes = image.elemSize();
  for (std::size_t i = 0; i < grid.raw_pixel.size(); ++i)
    if (const int j = grid.raw_pixel[i]; j >= 0) std::memcpy(out.data + i * bytes, image.data + std::size_t(j) * bytes, bytes);
  return out;
}

}  // namespace

cv::Mat toCloudGrid(const cv::Mat& image, const PinholeCamera& camera, const NormalOptions& options) {
  if (image.empty() || !options.undistorted_grid || !camera.hasDistortion()) return image;
  CV_Assert(image.cols == camera.width && image.rows == camera.height);
  return gatherToGrid(image, *sharedUndistortedGrid(camera));
}

OrganizedCloud makeOrganizedCloud(const cv::Mat& depth_m, const PinholeCamera& camera,
                                  const NormalOptions& options) {
  CV_Assert(depth_m.type() == CV_32FC1);
  if (options.undistorted_grid && camera.hasDistortion()) {
    NormalOptions raw = options;
    raw.undistorted_grid = false;
    const auto grid = sharedUndistortedGrid(camera);
    const std::shared_ptr<const std::vector<Eigen::Vector2f>> rays(grid, &grid->rays);  // shares the grid
    CV_Assert(depth_m.cols == camera.width && depth_m.rows == camera.height);
    return makeOrganizedCloudFromRays(gatherToGrid(depth_m, *grid), camera.undistorted(), raw, rays);
  }
  return makeOrganizedCloudFromRays(depth_m, camera, options, sharedPixelRays(camera));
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
      entry->texture = makeTexture(bgr, mask, options, lamp_shading);
    });
  });
  return entry->texture;
}

}  // namespace scanbench
