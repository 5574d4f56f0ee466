#include "sim/KinectV2Model.hpp"

#include "core/CpuFeatures.hpp"
#include "sim/KeyedRandom.hpp"
#include "sim/TimeOfFlight.hpp"
#include "sim/ValueNoise.hpp"

#include <emmintrin.h>
#include <immintrin.h>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <complex>
#include <stdexcept>

namespace scanbench {

namespace {

/// Rounds to the nearest integer, halves away from zero (std::lround without the library call).
/// |x| must be below 2^31: callers test that a pixel lies in the image first.
inline int roundToInt(double x) { return x >= 0 ? int(x + 0.5) : -int(-x + 0.5); }

/// Whether the pixel position (u, v) rounds to a pixel of a W x H image (false for NaN).
inline bool inImage(double u, double v, int W, int H) { return u > -0.5 && u < W - 0.5 && v > -0.5 && v < H - 0.5; }

/// Abramowitz and Stegun 4.4.46: acos on [0, 1] to within 2e-8 rad, without the library call.
inline double acosUnit(double x) {
  const double p = -0.0012624911 * x + 0.0066700901;
  const double poly = ((((((p * x - 0.0170881256) * x + 0.0308918810) * x - 0.0501743046) * x + 0.0889789874) * x -
                        0.2145988016) * x + 1.5707963050);
  return std::sqrt(std::max(0.0, 1.0 - x)) * poly;
}

/// sRGB-like gamma (1/2.2) of linear values in [0, 1] to 8 bits, by table (gammaEncode8's).
const std::array<std::uint8_t, 4097> kGammaTable = [] {
  std::array<std::uint8_t, 4097> t{};
  for (int i = 0; i <= 4096; ++i) t[i] = gammaEncode8(i / 4096.0);
  return t;
}();

/// A pixel's three linear channels (lanes 0-2) gamma encoded, plus the noise, rounded to the
/// nearest level and saturated to 8 bits, written to out[0..2].
inline void encodePixel(__m128 linear, float noise, std::uint8_t* out) {
  const __m128 x = _mm_max_ps(_mm_min_ps(linear, _mm_set1_ps(1.0f)), _mm_setzero_ps());
  const __m128i index = _mm_cvttps_epi32(_mm_add_ps(_mm_mul_ps(x, _mm_set1_ps(4096.0f)), _mm_set1_ps(0.5f)));
  alignas(16) std::int32_t i[4];
  _mm_store_si128(reinterpret_cast<__m128i*>(i), index);
  const __m128 level = _mm_add_ps(
      _mm_setr_ps(float(kGammaTable[i[0]]), float(kGammaTable[i[1]]), float(kGammaTable[i[2]]), 0.0f), _mm_set1_ps(noise));
  const __m128i rounded = _mm_cvtps_epi32(level);  // to nearest, ties to even, as cvRound
  const __m128i bytes = _mm_packus_epi16(_mm_packs_epi32(rounded, rounded), _mm_setzero_si128());
  const std::uint32_t packed = std::uint32_t(_mm_cvtsi128_si32(bytes));
  out[0] = std::uint8_t(packed), out[1] = std::uint8_t(packed >> 8), out[2] = std::uint8_t(packed >> 16);
}

}  // namespace

PinholeCamera kinectV2ColorIntrinsics() {
  PinholeCamera k;
  k.width = 1920;
  k.height = 1080;
  k.fx = k.fy = 1081.37;
  k.cx = 959.5;
  k.cy = 539.5;
  k.k1 = k.k2 = k.k3 = k.p1 = k.p2 = 0.0;
  return k;
}

bool KinectColorOptions::IsValid(std::string* error) const {
  std::string e;
  if (!intrinsics.IsValid(&e)) {
    if (error) *error = "color intrinsics: " + e;
    return false;
  }
  if (!(exposure_ms >= 0 && exposure_ms <= 100 && std::abs(delay_ms) <= 16 && noise_dn >= 0 && noise_dn <= 50)) {
    if (error) *error = "color: exposure_ms in [0, 100], |delay_ms| <= 16 (the reader pairs color within 20 ms), "
                        "noise_dn in [0, 50]";
    return false;
  }
  if (!offset_m.allFinite() || offset_m.norm() > 1.0) {
    if (error) *error = "color: offset_m must be finite and within 1 m";
    return false;
  }
  return true;
}

bool KinectV2Options::IsValid(std::string* error) const {
  if (!intrinsics.IsValid(error)) return false;
  if (color.enabled && !color.IsValid(error)) return false;
  if (!(min_range_m > 0 && max_range_m > min_range_m)) {
    if (error) *error = "range must satisfy 0 < min_range_m < max_range_m";
    return false;
  }
  if (!(max_incidence_deg > 0 && max_incidence_deg < 90)) {
    if (error) *error = "max_incidence_deg must be in (0, 90)";
    return false;
  }
  if (!(subframe_interval_ms >= 0 && subframe_interval_ms <= 30)) {
    if (error) *error = "subframe_interval_ms must be in [0, 30]";
    return false;
  }
  if (depth_stamp != "first_capture" && depth_stamp != "depth") {
    if (error) *error = "depth_stamp must be first_capture or depth";
    return false;
  }
  if (model != "tof" && model != "gaussian") {
    if (error) *error = "model must be tof or gaussian";
    return false;
  }
  if (!(interference_coherence >= 0 && interference_coherence <= 1)) {
    if (error) *error = "interference_coherence must be in [0, 1]";
    return false;
  }
  if (!(bilateral_sigma_m > 0 && multipath_samples >= 1 && multipath_samples <= 64 && ambient_nir >= 0 &&
        std::abs(range_offset_mm) <= 1000 && wiggling_amplitude_mm >= 0 && wiggling_period_m > 0 &&
        std::abs(temperature_drift_mm) <= 1000 && warmup_tau_s > 0 && powered_on_s >= 0 && motion_replane_m >= 0)) {
    if (error) *error = "effects: bilateral_sigma_m > 0, multipath_samples in [1, 64], ambient_nir >= 0, "
                        "wiggling_amplitude_mm >= 0, wiggling_period_m > 0, warmup_tau_s > 0, powered_on_s >= 0";
    return false;
  }
  if (!(reference_nir > 0 && min_amplitude >= 0 && saturation_amplitude > min_amplitude &&
        specular_gain >= 0 && specular_exponent >= 1 && max_unwrap_residual_m > 0)) {
    if (error) *error = "ToF parameters: reference_nir > 0, 0 <= min_amplitude < saturation_amplitude, "
                        "specular_gain >= 0, specular_exponent >= 1, max_unwrap_residual_m > 0";
    return false;
  }
  return true;
}

double kinectAxialSigma(const KinectV2Options& o, double z, double theta) {
  const double rest = M_PI / 2 - theta;
  const double g = theta * theta / (rest * rest);
  const double mm = o.noise_a0_mm + o.noise_a1_mm * z + o.noise_a2_mm * z * z +
                    o.noise_a3_mm * z * std::sqrt(z) * g;
  return std::max(0.0, mm) * 1e-3;
}

namespace {

/// A subset of an image's pixels cast again: which, along what, what they hit.
struct FlaggedCast {
  std::vector<int> pixels;
  std::vector<Eigen::Vector3f> dirs;
  std::vector<RayHit> hits;
};

/// Casts the pixels flagged in `mask` (W x H) from `origin` along `direction(pixel)`, listed tile
/// by tile (tile x tile pixels) so that each 16 rays cast together are neighbours. A list
/// (H = 1) is cast in its own order.
template <typename Direction>
void castFlagged(const RayCaster& caster, const Eigen::Vector3f& origin, const std::vector<std::uint8_t>& mask, int W,
                 int H, int tile, Direction&& direction, float max_range, FlaggedCast& out) {
  // Each band of tiles lists its own pixels in parallel; the bands are joined in order.
  const int bands = (H + tile - 1) / tile;
  thread_local std::vector<std::vector<int>> band_pixels_tls;
  std::vector<std::vector<int>>& band_pixels = band_pixels_tls;
  band_pixels.resize(std::size_t(bands));
  tbb::parallel_for(0, bands, [&](int b) {
    std::vector<int>& list = band_pixels[std::size_t(b)];
    list.clear();
    const int ty = b * tile;
    for (int tx = 0; tx < W; tx += tile)
      for (int v = ty; v < std::min(H, ty + tile); ++v)
        for (int u = tx; u < std::min(W, tx + tile); ++u)
          if (mask[std::size_t(v) * W + u]) list.push_back(v * W + u);
  });
  std::vector<int>& pixels = out.pixels;
  pixels.clear();
  for (const std::vector<int>& list : band_pixels) pixels.insert(pixels.end(), list.begin(), list.end());
  std::vector<Eigen::Vector3f>& dirs = out.dirs;
  dirs.resize(pixels.size());
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, pixels.size(), 4096), [&](const tbb::blocked_range<std::size_t>& r) {
    for (std::size_t j = r.begin(); j != r.end(); ++j) dirs[j] = direction(pixels[j]);
  });
  caster.castRays(origin, dirs, max_range, out.hits, true);
}

/// PinholeCamera::project in single precision, for the many points of an image.
struct FastProjector {
  float fx, fy, cx, cy, k1, k2, k3, p1, p2;
  bool distorted;
  explicit FastProjector(const PinholeCamera& K)
      : fx(float(K.fx)), fy(float(K.fy)), cx(float(K.cx)), cy(float(K.cy)), k1(float(K.k1)), k2(float(K.k2)),
        k3(float(K.k3)), p1(float(K.p1)), p2(float(K.p2)), distorted(K.hasDistortion()) {}
  /// The pixel (u, v) of a camera-frame point with positive z; false beyond the radius where
  /// the radial distortion turns back (outside a valid lens's image).
  bool operator()(const Eigen::Vector3f& p, float& u, float& v) const {
    float x = p.x() / p.z(), y = p.y() / p.z();
    if (distorted) {
      const float r2 = x * x + y * y;
      if (1 + r2 * (3 * k1 + r2 * (5 * k2 + r2 * 7 * k3)) <= 0) return false;
      const float radial = 1 + r2 * (k1 + r2 * (k2 + r2 * k3)), xy = x * y;
      const float xd = x * radial + 2 * p1 * xy + p2 * (r2 + 2 * x * x);
      y = y * radial + p1 * (r2 + 2 * y * y) + 2 * p2 * xy;
      x = xd;
    }
    u = fx * x + cx;
    v = fy * y + cy;
    return true;
  }
};

/// `out[i] = R * in[i]`, in parallel.
void rotateAll(const Eigen::Matrix3f& R, const std::vector<Eigen::Vector3f>& in, std::vector<Eigen::Vector3f>& out) {
  out.resize(in.size());
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, in.size(), 16384), [&](const tbb::blocked_range<std::size_t>& r) {
    for (std::size_t i = r.begin(); i != r.end(); ++i) out[i] = R * in[i];
  });
}

/// The four sub-rays of each listed pixel (`subrays_cam`: four per pixel), rotated by R, in parallel.
void subRays(const Eigen::Matrix3f& R, const std::vector<Eigen::Vector3f>& subrays_cam, const std::vector<int>& pixels,
             std::vector<Eigen::Vector3f>& out) {
  out.resize(pixels.size() * 4);
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, pixels.size(), 4096), [&](const tbb::blocked_range<std::size_t>& r) {
    for (std::size_t e = r.begin(); e != r.end(); ++e)
      for (int k = 0; k < 4; ++k) out[e * 4 + k] = R * subrays_cam[std::size_t(pixels[e]) * 4 + k];
  });
}

/// Amplitude of one return: Lambertian NIR reflectance plus the mirror lobe towards the camera
/// (the emitter sits beside the lens), falling with the square of the range.
double returnAmplitude(const KinectV2Options& o, const Material& m, double range_m, double cos_inc) {
  const double specular = m.specular > 0 ? m.specular * o.specular_gain * std::pow(cos_inc, o.specular_exponent) : 0.0;
  return (m.nir_reflectivity * cos_inc + specular) / (range_m * range_m);
}

#if defined(__x86_64__) && defined(__GNUC__)
#define SCANBENCH_SENSOR_AVX2 1

/// Four single-return pixels (one return in each capture, no edge, no mirror lobe), lane by
/// lane, as the scalar decode reads them.
struct PlainLanes {
  alignas(32) double range[3][4];    ///< each capture's range along the pixel's ray
  alignas(32) double cos_inc[3][4];  ///< |cos| of each capture's incidence (the first's is the centre's)
  alignas(32) double nir[3][4];      ///< each capture's surface's NIR reflectivity
  alignas(32) double deviate[3][4];  ///< the pixel's three normal deviates (zero without noise)
  alignas(32) double z_centre[4];    ///< the first capture's depth (the single-precision product)
  alignas(32) double range2[4];      ///< the first capture's squared range (single precision)
  alignas(32) double ray_z[4];       ///< the pixel's ray's z in the camera frame
};

void copyLane(PlainLanes& l, int from, int to) {
  for (int k = 0; k < 3; ++k) {
    l.range[k][to] = l.range[k][from];
    l.cos_inc[k][to] = l.cos_inc[k][from];
    l.nir[k][to] = l.nir[k][from];
    l.deviate[k][to] = l.deviate[k][from];
  }
  l.z_centre[to] = l.z_centre[from];
  l.range2[to] = l.range2[from];
  l.ray_z[to] = l.ray_z[from];
}

/// The options and constants the decode of a single-return pixel uses.
struct PlainConstants {
  double min_amplitude, saturation_amplitude, cos_max, ambient_nir;
  double a0, a1, a2, a3;  ///< the axial noise's coefficients (mm)
  double reference_nir, sqrt_f2, max_residual_m, systematic_m, min_range_m, max_range_m;
  double wiggling_m, wiggling_period_m;  ///< the wiggling's amplitude (0: none) and period
  std::array<double, 3> wrap, weight;
  double inv_weight_sum;
  bool noise;
};

__attribute__((target("avx2"))) inline __m256d splat(double x) { return _mm256_set1_pd(x); }

/// The scalar decode of four single-return pixels (renderTofDepth's decodePixel with one return
/// per capture and no lobe, multipath or interference), one per lane of an AVX2 register: each
/// lane the same double operations in the same order (no fused multiply-adds; the wiggling's
/// sine lane by lane with the library's).
/// Writes each lane's depth (0: invalid) to `out` and returns a bit per lane whose three
/// ranges decodeTofRanges leaves to the phase search (the caller decodes those itself).
__attribute__((target("avx2"))) int decodePlainAvx2(const PlainLanes& in, const PlainConstants& c, float* out) {
  const __m256d zero = _mm256_setzero_pd(), one = _mm256_set1_pd(1.0);
  // returnAmplitude: (rho cos + 0) / r^2.
  __m256d a[3], r[3];
  for (int k = 0; k < 3; ++k) {
    r[k] = _mm256_load_pd(in.range[k]);
    a[k] = _mm256_div_pd(_mm256_add_pd(_mm256_mul_pd(_mm256_load_pd(in.nir[k]), _mm256_load_pd(in.cos_inc[k])), zero),
                         _mm256_mul_pd(r[k], r[k]));
  }
  const __m256d cos_centre = _mm256_load_pd(in.cos_inc[0]);
  const __m256d ambient = _mm256_mul_pd(splat(c.ambient_nir), _mm256_load_pd(in.nir[0]));
  const __m256d amplitude = _mm256_min_pd(_mm256_min_pd(a[0], a[1]), a[2]);
  // Too weak, saturated or too oblique: no depth, whatever the decode.
  const __m256d rejected =
      _mm256_or_pd(_mm256_or_pd(_mm256_cmp_pd(amplitude, splat(c.min_amplitude), _CMP_LT_OQ),
                                _mm256_cmp_pd(_mm256_add_pd(a[0], ambient), splat(c.saturation_amplitude), _CMP_GT_OQ)),
                   _mm256_cmp_pd(cos_centre, splat(c.cos_max), _CMP_LT_OQ));
  // acosUnit(min(1, cos)).
  const __m256d x = _mm256_min_pd(cos_centre, one);
  __m256d p = _mm256_add_pd(_mm256_mul_pd(splat(-0.0012624911), x), splat(0.0066700901));
  for (const double coefficient : {-0.0170881256, 0.0308918810, -0.0501743046, 0.0889789874, -0.2145988016, 1.5707963050})
    p = _mm256_add_pd(_mm256_mul_pd(p, x), splat(coefficient));
  const __m256d theta = _mm256_mul_pd(_mm256_sqrt_pd(_mm256_max_pd(_mm256_sub_pd(one, x), zero)), p);
  // kinectAxialSigma.
  const __m256d z = _mm256_load_pd(in.z_centre);
  const __m256d rest = _mm256_sub_pd(splat(M_PI / 2), theta);
  const __m256d g = _mm256_div_pd(_mm256_mul_pd(theta, theta), _mm256_mul_pd(rest, rest));
  const __m256d mm = _mm256_add_pd(
      _mm256_add_pd(_mm256_add_pd(splat(c.a0), _mm256_mul_pd(splat(c.a1), z)), _mm256_mul_pd(_mm256_mul_pd(splat(c.a2), z), z)),
      _mm256_mul_pd(_mm256_mul_pd(_mm256_mul_pd(splat(c.a3), z), _mm256_sqrt_pd(z)), g));
  const __m256d sigma_ref = _mm256_mul_pd(_mm256_max_pd(mm, zero), splat(1e-3));
  const __m256d a_ref = _mm256_div_pd(_mm256_mul_pd(splat(c.reference_nir), cos_centre), _mm256_load_pd(in.range2));
  // The noisy ranges.
  __m256d d[3];
  const __m256d scale = _mm256_mul_pd(
      _mm256_div_pd(_mm256_mul_pd(_mm256_mul_pd(_mm256_mul_pd(sigma_ref, splat(4.0)), splat(M_PI)), splat(c.sqrt_f2)),
                    splat(kSpeedOfLight)),
      a_ref);
  const __m256d lit = _mm256_cmp_pd(ambient, zero, _CMP_NEQ_UQ);
  for (int k = 0; k < 3; ++k) {
    __m256d noise = zero;
    if (c.noise) {
      __m256d sigma = _mm256_div_pd(scale, a[k]);
      const __m256d shot = _mm256_mul_pd(sigma, _mm256_sqrt_pd(_mm256_add_pd(one, _mm256_div_pd(ambient, a[k]))));
      sigma = _mm256_blendv_pd(sigma, shot, lit);
      noise = _mm256_and_pd(_mm256_mul_pd(sigma, _mm256_load_pd(in.deviate[k])), _mm256_cmp_pd(a[k], zero, _CMP_GT_OQ));
    }
    d[k] = _mm256_add_pd(r[k], _mm256_div_pd(_mm256_mul_pd(noise, splat(c.wrap[k])), splat(2 * M_PI)));
  }
  // decodeTofRanges.
  const __m256d lo = _mm256_min_pd(_mm256_min_pd(d[0], d[1]), d[2]);
  const __m256d hi = _mm256_max_pd(_mm256_max_pd(d[0], d[1]), d[2]);
  const __m256d direct = _mm256_and_pd(_mm256_and_pd(_mm256_cmp_pd(lo, zero, _CMP_GE_OQ), _mm256_cmp_pd(hi, splat(9.0), _CMP_LE_OQ)),
                                       _mm256_cmp_pd(_mm256_sub_pd(hi, lo), splat(0.1), _CMP_LE_OQ));
  const __m256d mean = _mm256_mul_pd(
      _mm256_add_pd(_mm256_add_pd(_mm256_mul_pd(splat(c.weight[0]), d[0]), _mm256_mul_pd(splat(c.weight[1]), d[1])),
                    _mm256_mul_pd(splat(c.weight[2]), d[2])),
      splat(c.inv_weight_sum));
  __m256d cost = zero;
  for (int k = 0; k < 3; ++k) {
    const __m256d dev = _mm256_sub_pd(d[k], mean);
    cost = _mm256_add_pd(cost, _mm256_mul_pd(_mm256_mul_pd(splat(c.weight[k]), dev), dev));
  }
  const __m256d residual = _mm256_sqrt_pd(_mm256_mul_pd(cost, splat(c.inv_weight_sum)));
  __m256d range = _mm256_add_pd(mean, splat(c.systematic_m));
  if (c.wiggling_m > 0) {
    alignas(32) double decoded_m[4], wiggle[4];
    _mm256_store_pd(decoded_m, mean);
    for (int j = 0; j < 4; ++j) wiggle[j] = c.wiggling_m * std::sin(2 * M_PI * decoded_m[j] / c.wiggling_period_m);
    range = _mm256_add_pd(range, _mm256_load_pd(wiggle));
  }
  const __m256d depth = _mm256_mul_pd(range, _mm256_load_pd(in.ray_z));
  const __m256d invalid =
      _mm256_or_pd(_mm256_or_pd(rejected, _mm256_cmp_pd(residual, splat(c.max_residual_m), _CMP_NLE_UQ)),
                   _mm256_or_pd(_mm256_cmp_pd(depth, splat(c.min_range_m), _CMP_LT_OQ),
                                _mm256_cmp_pd(depth, splat(c.max_range_m), _CMP_GT_OQ)));
  _mm_storeu_ps(out, _mm256_cvtpd_ps(_mm256_andnot_pd(invalid, depth)));
  const int rejected_lanes = _mm256_movemask_pd(rejected), direct_lanes = _mm256_movemask_pd(direct);
  return ~(rejected_lanes | direct_lanes) & 0xf;
}

/// The driver's edge filter (renderTofDepth's) on the pixels u0 <= u < u1 of a row with a row
/// above and below it (`rows`: above, at, below), eight at a time; u1 - u0 a multiple of 8 and
/// 1 <= u0, u1 < the width. The scalar filter's float comparisons, minima and maxima.
__attribute__((target("avx2"))) void edgeFilterAvx2(const float* const rows[3], float* out, int u0, int u1,
                                                    float edge_jump_m) {
  const __m256 zero = _mm256_setzero_ps();
  for (int u = u0; u < u1; u += 8) {
    const __m256 z = _mm256_loadu_ps(rows[1] + u);
    const __m256 tau = _mm256_max_ps(_mm256_mul_ps(_mm256_set1_ps(0.01f), z), _mm256_set1_ps(0.005f));
    const __m256 near_bound = _mm256_sub_ps(z, tau), far_bound = _mm256_add_ps(z, tau);
    __m256 nearer = zero, farther = zero, lo = z, hi = z;
    for (int dv = 0; dv < 3; ++dv)
      for (int du = -1; du <= 1; ++du) {
        if (dv == 1 && du == 0) continue;
        const __m256 q = _mm256_loadu_ps(rows[dv] + u + du);
        const __m256 valid = _mm256_cmp_ps(q, zero, _CMP_GT_OQ);
        nearer = _mm256_or_ps(nearer, _mm256_and_ps(valid, _mm256_cmp_ps(q, near_bound, _CMP_LT_OQ)));
        farther = _mm256_or_ps(farther, _mm256_and_ps(valid, _mm256_cmp_ps(q, far_bound, _CMP_GT_OQ)));
        lo = _mm256_blendv_ps(lo, _mm256_min_ps(q, lo), valid);
        hi = _mm256_blendv_ps(hi, _mm256_max_ps(q, hi), valid);
      }
    const __m256 jump = _mm256_cmp_ps(_mm256_sub_ps(hi, lo), _mm256_set1_ps(edge_jump_m), _CMP_GT_OQ);
    const __m256 keep = _mm256_andnot_ps(_mm256_and_ps(jump, _mm256_and_ps(nearer, farther)),
                                         _mm256_cmp_ps(z, zero, _CMP_GT_OQ));
    _mm256_storeu_ps(out + u, _mm256_and_ps(keep, z));
  }
}

/// The gamma table's levels as 32-bit integers, for gathers.
const std::array<std::int32_t, 4097> kGammaLevels = [] {
  std::array<std::int32_t, 4097> t{};
  for (int i = 0; i <= 4096; ++i) t[i] = kGammaTable[i];
  return t;
}();

/// Eight pixels encoded as encodePixel encodes each, the same bits: `linear` holds their
/// channels interleaved (24 floats), `noise` one value per pixel; out[0..23] gets the bytes.
__attribute__((target("avx2"))) void encodeEightAvx2(const float* linear, const float* noise, std::uint8_t* out) {
  const __m256 one = _mm256_set1_ps(1.0f), zero = _mm256_setzero_ps();
  const __m256 levels = _mm256_set1_ps(4096.0f), half = _mm256_set1_ps(0.5f);
  const __m256 pixel_noise = _mm256_loadu_ps(noise);
  // Which pixel each of the 24 channels belongs to, eight channels to a vector.
  const __m256i pixel_of[3] = {_mm256_setr_epi32(0, 0, 0, 1, 1, 1, 2, 2), _mm256_setr_epi32(2, 3, 3, 3, 4, 4, 4, 5),
                               _mm256_setr_epi32(5, 5, 6, 6, 6, 7, 7, 7)};
  // The low byte of each 32-bit lane to the lane's first four bytes, then both lanes' together.
  const __m256i low_bytes = _mm256_setr_epi8(0, 4, 8, 12, -1, -1, -1, -1, -1, -1, -1, -1, -1, -1, -1, -1, 0, 4, 8, 12,
                                             -1, -1, -1, -1, -1, -1, -1, -1, -1, -1, -1, -1);
  const __m256i join = _mm256_setr_epi32(0, 4, 1, 1, 1, 1, 1, 1);
  for (int k = 0; k < 3; ++k) {
    const __m256 x = _mm256_max_ps(_mm256_min_ps(_mm256_loadu_ps(linear + 8 * k), one), zero);
    const __m256i index = _mm256_cvttps_epi32(_mm256_add_ps(_mm256_mul_ps(x, levels), half));
    const __m256i table = _mm256_mask_i32gather_epi32(_mm256_setzero_si256(), kGammaLevels.data(), index,
                                                      _mm256_set1_epi32(-1), 4);
    const __m256 level = _mm256_add_ps(_mm256_cvtepi32_ps(table), _mm256_permutevar8x32_ps(pixel_noise, pixel_of[k]));
    // Rounded to nearest as cvRound; saturated to 8 bits as the two saturating packs do.
    const __m256i rounded = _mm256_min_epi32(_mm256_max_epi32(_mm256_cvtps_epi32(level), _mm256_setzero_si256()),
                                             _mm256_set1_epi32(255));
    const __m256i bytes = _mm256_permutevar8x32_epi32(_mm256_shuffle_epi8(rounded, low_bytes), join);
    _mm_storel_epi64(reinterpret_cast<__m128i*>(out + 8 * k), _mm256_castsi256_si128(bytes));
  }
}
#endif

/// Whether the AVX2 passes (decode, edge filter, color encode) run: asked for and the CPU has it.
bool avx2Passes(const KinectV2Options& o) {
#ifdef SCANBENCH_SENSOR_AVX2
  return o.simd && cpuHasAvx2();
#else
  (void)o;
  return false;
#endif
}

}  // namespace

KinectV2Model::KinectV2Model(KinectV2Options options) : options_(std::move(options)) {
  std::string error;
  if (!options_.IsValid(&error)) throw std::invalid_argument("sensor: " + error);
  const auto& K = options_.intrinsics;
  rays_cam_.resize(static_cast<std::size_t>(K.width) * K.height);
  subrays_cam_.resize(rays_cam_.size() * 4);
  for (int v = 0; v < K.height; ++v)
    for (int u = 0; u < K.width; ++u) {
      rays_cam_[v * K.width + u] = K.unproject(u, v, 1.0).normalized().cast<float>();
      for (int k = 0; k < 4; ++k)
        subrays_cam_[(v * K.width + u) * 4 + k] =
            K.unproject(u + ((k & 1) ? 0.25 : -0.25), v + ((k & 2) ? 0.25 : -0.25), 1.0).normalized().cast<float>();
    }
  if (options_.color.enabled) {
    const auto& C = options_.color.intrinsics;
    color_rays_cam_.resize(static_cast<std::size_t>(C.width) * C.height);
    for (int v = 0; v < C.height; ++v)
      for (int u = 0; u < C.width; ++u)
        color_rays_cam_[std::size_t(v) * C.width + u] = C.unproject(u, v, 1.0).normalized().cast<float>();
  }
}

double KinectV2Model::depthTimeAfterFirstCapture(const KinectV2Options& options) {
  if (options.model != "tof") return 0.0;
  double weighted = 0, weights = 0;
  for (int k = 0; k < 3; ++k) {
    const double w = kKinectFrequencies[k] * kKinectFrequencies[k];  // as the decode weighs them
    weighted += w * k * options.subframe_interval_ms * 1e-3, weights += w;  // captureOffsets()
  }
  return weighted / weights;
}

Frame KinectV2Model::render(const RayCaster& caster, const World& world,
                            const Eigen::Isometry3d& T_world_cam, double t, int camera,
                            std::uint64_t noise_seed, std::uint64_t frame_key) const {
  return render(caster, world, {T_world_cam, T_world_cam, T_world_cam}, t, camera, noise_seed, frame_key);
}

Frame KinectV2Model::render(const RayCaster& caster, const World& world,
                            const std::array<Eigen::Isometry3d, 3>& T_world_cam_at, double t, int camera,
                            std::uint64_t noise_seed, std::uint64_t frame_key,
                            const std::vector<Eigen::Vector3d>& other_emitters) const {
  const Eigen::Isometry3d& T_world_cam = T_world_cam_at[0];
  const auto& K = options_.intrinsics;
  const Eigen::Matrix3f R = T_world_cam.linear().cast<float>();
  // Per-thread scratch kept across frames: fresh buffers of this size cost page faults.
  thread_local std::vector<Eigen::Vector3f> dirs_tls;
  std::vector<Eigen::Vector3f>& dirs = dirs_tls;  // lambdas run on other threads: bind the caller's
  rotateAll(R, rays_cam_, dirs);
  const Eigen::Vector3f origin = T_world_cam.translation().cast<float>();
  thread_local std::vector<RayHit> hits_tls;
  std::vector<RayHit>& hits = hits_tls;
  // Rays reach a little past the far limit so that the range check below decides.
  caster.castImage(origin, dirs, K.width, K.height, float(options_.max_range_m * 1.5), hits);

  Frame frame;
  frame.t = t;
  frame.camera = camera;
  frame.depth_m = cv::Mat(K.height, K.width, CV_32FC1, cv::Scalar(0));
  frame.depth_true_m = cv::Mat(K.height, K.width, CV_32FC1, cv::Scalar(0));
  frame.amplitude = cv::Mat(K.height, K.width, CV_32FC1, cv::Scalar(0));
  frame.material = cv::Mat(K.height, K.width, CV_16UC1, cv::Scalar(65535));
  frame.defect = cv::Mat(K.height, K.width, CV_16UC1, cv::Scalar(0));
  const double cos_max = std::cos(options_.max_incidence_deg * M_PI / 180);
  const bool tof = options_.model == "tof";
  const std::uint64_t frame_seed = splitmix64(noise_seed ^ splitmix64(frame_key));
  tbb::parallel_for(0, K.height, [&](int v) {
    float* depth = frame.depth_m.ptr<float>(v);
    float* depth_true = frame.depth_true_m.ptr<float>(v);
    float* amplitude = frame.amplitude.ptr<float>(v);
    std::uint16_t* material = frame.material.ptr<std::uint16_t>(v);
    std::uint16_t* defect = frame.defect.ptr<std::uint16_t>(v);
    for (int u = 0; u < K.width; ++u) {
      const int i = v * K.width + u;
      const RayHit& h = hits[i];
      if (h.range <= 0) continue;
      const double z = h.range * rays_cam_[i].z();
      const double cos_inc = std::abs(double(h.normal.dot(dirs[i])));
      depth_true[u] = static_cast<float>(z);
      amplitude[u] = static_cast<float>(returnAmplitude(options_, world.materials[h.material], h.range, cos_inc));
      material[u] = h.material;
      defect[u] = h.object;
      if (tof) continue;  // decoded below from the pixel's phasors
      if (z < options_.min_range_m || z > options_.max_range_m || cos_inc < cos_max) continue;
      double z_meas = z;
      if (options_.noise) {
        const double theta = acosUnit(std::min(1.0, cos_inc));
        z_meas += kinectAxialSigma(options_, z, theta) * normalDeviate(frame_seed ^ std::uint64_t(i) * 0x2545F4914F6CDD1DULL);
      }
      depth[u] = static_cast<float>(z_meas);
    }
  });
  if (tof) renderTofDepth(caster, world, T_world_cam_at, dirs, hits, frame_seed, t, other_emitters, frame.depth_m);
  return frame;
}


void KinectV2Model::renderTofDepth(const RayCaster& caster, const World& world,
                                   const std::array<Eigen::Isometry3d, 3>& T_world_cam,
                                   const std::vector<Eigen::Vector3f>& dirs0, const std::vector<RayHit>& hits, std::uint64_t frame_seed, double t,
                                   const std::vector<Eigen::Vector3d>& other_emitters, cv::Mat& depth_m) const {
  const auto& K = options_.intrinsics;
  const int W = K.width, H = K.height;
  const Eigen::Matrix3f R = T_world_cam[0].linear().cast<float>();
  const Eigen::Vector3f origin = T_world_cam[0].translation().cast<float>();
  // Pixels at a depth edge get sub-rays over their footprint.
  // Depth edges: a 4-neighbour more than 1 cm or 2 % away, or a hit beside no hit.
  thread_local std::vector<std::uint8_t> edge_tls;
  std::vector<std::uint8_t>& edge = edge_tls;
  edge.assign(static_cast<std::size_t>(W) * H, 0);
  tbb::parallel_for(0, H, [&](int v) {
    for (int u = 0; u < W; ++u) {
      const float r = hits[v * W + u].range;
      for (const auto& [du, dv] : {std::pair{1, 0}, std::pair{-1, 0}, std::pair{0, 1}, std::pair{0, -1}}) {
        const int uu = u + du, vv = v + dv;
        if (uu < 0 || vv < 0 || uu >= W || vv >= H) continue;
        const float q = hits[vv * W + uu].range;
        if ((r > 0) != (q > 0) || std::abs(r - q) > std::max(0.01f, 0.02f * r)) edge[v * W + u] = 1;
      }
    }
  });
  // Pixels at a depth edge get sub-rays over their footprint.
  thread_local std::vector<int> edge_pixels_tls;
  std::vector<int>& edge_pixels = edge_pixels_tls;
  edge_pixels.clear();
  if (options_.edge_subrays)  // in 2 x 2 pixel blocks: the 16 sub-rays cast together are neighbours
    for (int by = 0; by < H; by += 2)
      for (int bx = 0; bx < W; bx += 2)
        for (int v = by; v < std::min(H, by + 2); ++v)
          for (int u = bx; u < std::min(W, bx + 2); ++u)
            if (edge[v * W + u]) edge_pixels.push_back(v * W + u);
  thread_local std::vector<Eigen::Vector3f> sub_dirs_tls;
  std::vector<Eigen::Vector3f>& sub_dirs = sub_dirs_tls;
  subRays(R, subrays_cam_, edge_pixels, sub_dirs);
  thread_local std::vector<RayHit> sub_hits_tls;
  std::vector<RayHit>& sub_hits = sub_hits_tls;
  const float max_range = float(options_.max_range_m * 1.5);
  caster.castRays(origin, sub_dirs, max_range, sub_hits, true);
  thread_local std::vector<int> edge_index_tls;
  std::vector<int>& edge_index = edge_index_tls;
  edge_index.assign(static_cast<std::size_t>(W) * H, -1);
  for (std::size_t e = 0; e < edge_pixels.size(); ++e) edge_index[edge_pixels[e]] = static_cast<int>(e);
  // Each frequency's raw frames are captured at their own time: when the camera has moved in
  // between, each pixel's returns are taken again from where it was (the edge pixels stay those
  // of the first). Unmoved, all three share the first cast. Moved by little (every surface
  // point shifts by under motion_replane_m), a pixel's moved ray is met exactly with the
  // triangle the first capture saw where it lands (moveRay below), or cast again where that
  // cannot be trusted; edge pixels' sub-rays are cast again. Moved by more, every ray is cast.
  struct Capture {
    const std::vector<Eigen::Vector3f>* dirs;
    const std::vector<RayHit>* hits;
    const std::vector<RayHit>* sub_hits;
    const std::vector<Eigen::Vector3f>* sub_dirs;
    Eigen::Matrix3f R;
  };
  std::array<Capture, 3> captures;
  thread_local std::array<std::vector<RayHit>, 2> moved_hits_tls, moved_sub_hits_tls;
  thread_local std::array<std::vector<Eigen::Vector3f>, 2> moved_dirs_tls, moved_sub_dirs_tls;
  auto& moved_hits = moved_hits_tls;
  auto& moved_sub_hits = moved_sub_hits_tls;
  auto& moved_dirs = moved_dirs_tls;
  auto& moved_sub_dirs = moved_sub_dirs_tls;
  const Eigen::Isometry3f T_cam0_world = T_world_cam[0].inverse().cast<float>();
  const FastProjector project(K);
  // The first capture's sample nearest to where world point p lies in its image: an edge
  // pixel's sub-ray (the quadrant p falls in), else the pixel's own ray; no hit outside the
  // image or where the sample hit nothing.
  struct Sample {
    const RayHit* hit = nullptr;
    bool at_edge = false;
  };
  const auto sampleAt = [&](const Eigen::Vector3f& p) {
    Sample s;
    const Eigen::Vector3f c = T_cam0_world * p;
    float qu, qv;
    if (c.z() <= 0 || !project(c, qu, qv) || !inImage(qu, qv, W, H)) return s;
    const int pu = roundToInt(qu), pv = roundToInt(qv);
    if (pu < 0 || pv < 0 || pu >= W || pv >= H) return s;
    const int j = pv * W + pu;
    const int e = edge_index[j];  // -1 also for edge pixels when there are no sub-rays
    s.at_edge = edge[j] != 0;
    s.hit = e >= 0 ? &sub_hits[std::size_t(e) * 4 + (qu >= float(pu) ? 1 : 0) + (qv >= float(pv) ? 2 : 0)] : &hits[j];
    if (s.hit->range <= 0) s.hit = nullptr;
    return s;
  };
  const auto same = [](const RayHit* a, const RayHit& b) { return a && a->triangle == b.triangle && a->mesh == b.mesh; };
  // Beside a depth edge, a nearer surface the small baseline brings in front of the moved ray
  // (ok, d) shows in the first capture's samples halfway and three quarters of the way to its
  // hit on `h` at `range`.
  const auto parallaxClear = [&](const Eigen::Vector3f& ok, const Eigen::Vector3f& d, float range, const RayHit& h) {
    return same(sampleAt(ok + 0.5f * range * d).hit, h) && same(sampleAt(ok + 0.75f * range * d).hit, h);
  };
  // A pixel's ray (ok, d) in a later capture, from its first capture's hit `h0` along `d0`:
  // into `out`, or false when it must be cast. Where it meets h0's plane tells which triangle
  // the first capture saw there; the ray is met exactly with that triangle, and where that
  // is not h0's, the first capture must have seen it where the ray meets it too. Beside a depth
  // edge it must also pass the parallax samples.
  const auto moveRay = [&](const Eigen::Vector3f& ok, const Eigen::Vector3f& d, const RayHit& h0,
                           const Eigen::Vector3f& d0, RayHit& out) {
    if (h0.range <= 0) return false;  // something may come into view
    const float denom = h0.normal.dot(d);
    if (std::abs(denom) < 1e-3f) return false;
    const float tp = h0.normal.dot(origin + h0.range * d0 - ok) / denom;
    if (tp <= 0) return false;
    const Sample s = sampleAt(ok + tp * d);
    if (!s.hit) return false;
    const RayHit& seen = *s.hit;
    const float t = caster.intersectTriangle(seen.mesh, seen.triangle, ok, d);
    if (t <= 0) return false;
    bool beside_edge = s.at_edge;
    if (!same(&seen, h0)) {
      const Sample s1 = sampleAt(ok + t * d);
      if (!same(s1.hit, seen)) return false;
      beside_edge |= s1.at_edge;
    }
    if (beside_edge && !parallaxClear(ok, d, t, seen)) return false;
    out = seen;
    out.range = t;
    return true;
  };
  // Pixels with no depth edge or crease (a 4-neighbour's normal more than 26 deg away, or
  // another mesh) within kEdgeClearance pixels (computed on first use): beyond what motion under
  // motion_replane_m moves a ray's landing point (2.2 px at 0.5 m) or the parallax samples of a
  // nearer surface.
  constexpr int kEdgeClearance = 3;
  thread_local std::vector<std::uint8_t> edge_free_tls, edge_row_tls, edge_pairs_tls;
  bool edge_free_made = false;
  const auto edgeFree = [&]() -> const std::vector<std::uint8_t>& {
    std::vector<std::uint8_t>& edge_free = edge_free_tls;
    if (edge_free_made) return edge_free;
    // Whether each pixel meets a crease with its right (bit 0) and lower (bit 1) neighbour,
    // each pair once: either has no hit, they lie on different meshes, or their normals are
    // more than 26 deg apart.
    std::vector<std::uint8_t>& pairs = edge_pairs_tls;
    std::vector<std::uint8_t>& near_row = edge_row_tls;  // an edge within the clearance along the row
    pairs.resize(edge.size());
    near_row.resize(edge.size());
    edge_free.resize(edge.size());
    const auto crease = [](const RayHit& a, const RayHit& b) {
      return a.range <= 0 || b.range <= 0 || b.mesh != a.mesh || a.normal.dot(b.normal) < 0.9f;
    };
    tbb::parallel_for(0, H, [&](int v) {
      const std::size_t row = std::size_t(v) * W;
      for (int u = 0; u < W; ++u) {
        const std::size_t i = row + u;
        pairs[i] = std::uint8_t((u + 1 < W && crease(hits[i], hits[i + 1])) | (v + 1 < H && crease(hits[i], hits[i + W])) << 1);
      }
    });
    tbb::parallel_for(0, H, [&](int v) {
      const std::size_t row = std::size_t(v) * W;
      int last = -1000000;  // the last edge or crease at or before u + clearance
      for (int u = 0; u < W + kEdgeClearance; ++u) {
        if (u < W) {
          const std::size_t i = row + u;
          if (edge[i] || hits[i].range <= 0 || pairs[i] || (u > 0 && (pairs[i - 1] & 1)) || (v > 0 && (pairs[i - W] & 2)))
            last = u;
        }
        const int c = u - kEdgeClearance;  // the pixel whose window ends at u
        if (c >= 0) near_row[row + c] = last >= c - kEdgeClearance ? 1 : 0;
      }
    });
    tbb::parallel_for(0, H, [&](int v) {
      const int v0 = std::max(0, v - kEdgeClearance), v1 = std::min(H - 1, v + kEdgeClearance);
      std::uint8_t* out = edge_free.data() + std::size_t(v) * W;
      std::fill(out, out + W, std::uint8_t(1));
      for (int vv = v0; vv <= v1; ++vv) {
        const std::uint8_t* near = near_row.data() + std::size_t(vv) * W;
        for (int u = 0; u < W; ++u) out[u] &= std::uint8_t(near[u] ^ 1);
      }
    });
    edge_free_made = true;
    return edge_free;
  };
  // The middle capture lies between the other two: where the first and the last saw the same
  // triangle along a ray, so does the middle one (the triangle is convex and the camera moves
  // smoothly over the 20 ms), and its hit is where its own ray meets that triangle's plane. Only
  // where they differ (the ray crossed onto another triangle or surface) is the middle one
  // found as the others are. Holds when the middle pose is the others' mean to within 5 % of
  // their difference (and 10 um, 10 urad), as along any smooth motion.
  const auto between = [&] {
    const Eigen::Isometry3d T_20 = T_world_cam[0].inverse() * T_world_cam[2];
    const Eigen::Isometry3d T_10 = T_world_cam[0].inverse() * T_world_cam[1];
    const Eigen::Quaterniond q_mid = Eigen::Quaterniond::Identity().slerp(0.5, Eigen::Quaterniond(T_20.linear()));
    const double off_translation = (T_10.translation() - 0.5 * T_20.translation()).norm();
    const double off_rotation = q_mid.angularDistance(Eigen::Quaterniond(T_10.linear()));
    return off_translation <= 0.05 * T_20.translation().norm() + 1e-5 &&
           off_rotation <= 0.05 * Eigen::AngleAxisd(T_20.linear()).angle() + 1e-5;
  };
  // A hit from `h` (seen along d0 from o0) for the ray (ok, d) on h's plane; false if the ray
  // runs along the plane or meets it behind.
  const auto onPlaneOf = [](const RayHit& h, const Eigen::Vector3f& o0, const Eigen::Vector3f& d0,
                            const Eigen::Vector3f& ok, const Eigen::Vector3f& d, RayHit& out) {
    const float denom = h.normal.dot(d);
    if (std::abs(denom) < 1e-3f) return false;
    const float t = h.normal.dot(o0 + h.range * d0 - ok) / denom;
    if (t <= 0) return false;
    out = h;
    out.range = t;
    return true;
  };
  const auto sameTriangle = [](const RayHit& a, const RayHit& b) {
    return a.range > 0 && b.range > 0 && a.triangle == b.triangle && a.mesh == b.mesh;
  };
  // Where the first and last captures saw two different triangles along a ray, the middle
  // capture's ray is met with both, and the nearer hit taken; false if it meets neither.
  const auto nearerOfTwo = [&](const RayHit& a, const RayHit& b, const Eigen::Vector3f& ok, const Eigen::Vector3f& d,
                               RayHit& out) {
    const float ta = a.range > 0 ? caster.intersectTriangle(a.mesh, a.triangle, ok, d) : 0.0f;
    const float tb = b.range > 0 ? caster.intersectTriangle(b.mesh, b.triangle, ok, d) : 0.0f;
    if (ta <= 0 && tb <= 0) return false;
    const bool take_a = ta > 0 && (tb <= 0 || ta <= tb);
    out = take_a ? a : b;
    out.range = take_a ? ta : tb;
    return true;
  };
  // The moved rays (ok, dirs) of a later capture into `moved`: `first(i)` where it finds pixel
  // i's hit, else moveRay, else cast (tile by tile). An edge pixel's own ray is not decoded
  // (its sub-rays are): the first capture's stands.
  const auto moveCentres = [&](const Eigen::Vector3f& ok, const std::vector<Eigen::Vector3f>& dirs,
                               std::vector<RayHit>& moved, const auto& first) {
    moved.resize(hits.size());
    thread_local std::vector<std::uint8_t> recast_tls;
    std::vector<std::uint8_t>& recast = recast_tls;
    recast.assign(moved.size(), 0);
    tbb::parallel_for(0, H, [&](int v) {
      for (int u = 0; u < W; ++u) {
        const int i = v * W + u;
        if (edge_index[i] >= 0) moved[i] = hits[i];
        else if (!first(i) && !moveRay(ok, dirs[i], hits[i], dirs0[i], moved[i])) recast[i] = 1;
      }
    });
    thread_local FlaggedCast again_tls;
    FlaggedCast& again = again_tls;
    castFlagged(caster, ok, recast, W, H, 4, [&](int i) { return dirs[i]; }, max_range, again);
    for (std::size_t j = 0; j < again.pixels.size(); ++j) moved[again.pixels[j]] = again.hits[j];
  };
  bool last_by_reuse = false;  // the last capture was found by reuse (not cast whole)
  for (const int k : {0, 2, 1}) {
    if (k == 0 || T_world_cam[k].isApprox(T_world_cam[0], 1e-12)) {
      captures[k] = {&dirs0, &hits, &sub_hits, &sub_dirs, R};
      continue;
    }
    const Eigen::Matrix3f Rk = T_world_cam[k].linear().cast<float>();
    const Eigen::Vector3f ok = T_world_cam[k].translation().cast<float>();
    auto& dirs = moved_dirs[k - 1];
    rotateAll(Rk, rays_cam_, dirs);
    auto& sdirs = moved_sub_dirs[k - 1];
    subRays(Rk, subrays_cam_, edge_pixels, sdirs);
    const Eigen::Isometry3d T_k0 = T_world_cam[0].inverse() * T_world_cam[k];
    const double shift = T_k0.translation().norm() +
                         Eigen::AngleAxisd(T_k0.linear()).angle() * options_.max_range_m * 1.5;
    auto& moved = moved_hits[k - 1];
    auto& moved_sub = moved_sub_hits[k - 1];
    const bool sandwiched = k == 1 && last_by_reuse && captures[2].hits != &hits && shift <= options_.motion_replane_m &&
                            between();
    if (sandwiched) {
      const std::vector<RayHit>& last = *captures[2].hits;
      const std::vector<RayHit>& last_sub = *captures[2].sub_hits;
      moveCentres(ok, dirs, moved, [&](int i) {
        return sameTriangle(hits[i], last[i]) ? onPlaneOf(hits[i], origin, dirs0[i], ok, dirs[i], moved[i])
                                              : nearerOfTwo(hits[i], last[i], ok, dirs[i], moved[i]);
      });
      // The sub-rays the same way; those that changed triangle are cast, 16 neighbours at a time
      // (a sub-ray's neighbours in its list are its pixel's and the next edge pixel's).
      moved_sub.resize(sub_hits.size());
      thread_local std::vector<std::uint8_t> cast_sub_tls;
      std::vector<std::uint8_t>& cast_sub = cast_sub_tls;
      cast_sub.resize(sub_hits.size());
      tbb::parallel_for(tbb::blocked_range<std::size_t>(0, sub_hits.size(), 2048), [&](const tbb::blocked_range<std::size_t>& r) {
        for (std::size_t j = r.begin(); j != r.end(); ++j)
          cast_sub[j] = !(sameTriangle(sub_hits[j], last_sub[j])
                              ? onPlaneOf(sub_hits[j], origin, sub_dirs[j], ok, sdirs[j], moved_sub[j])
                              : nearerOfTwo(sub_hits[j], last_sub[j], ok, sdirs[j], moved_sub[j]));
      });
      thread_local FlaggedCast changed_tls;
      FlaggedCast& changed = changed_tls;
      castFlagged(caster, ok, cast_sub, int(sub_hits.size()), 1, 16, [&](int j) { return sdirs[std::size_t(j)]; },
                  max_range, changed);
      for (std::size_t c = 0; c < changed.pixels.size(); ++c) moved_sub[std::size_t(changed.pixels[c])] = changed.hits[c];
      captures[k] = {&moved_dirs[k - 1], &moved_hits[k - 1], &moved_sub_hits[k - 1], &moved_sub_dirs[k - 1], Rk};
      continue;
    }
    if (k == 2) last_by_reuse = shift <= options_.motion_replane_m;
    if (shift > options_.motion_replane_m) {
      caster.castImage(ok, dirs, W, H, max_range, moved);
    } else {
      // Far from any depth edge or crease, nothing can come in front of the first hit's surface
      // (surfaces that pass through each other meet at a crease): where the moved ray still
      // meets the first hit's own triangle, that is its hit.
      const std::vector<std::uint8_t>& clear = edgeFree();
      moveCentres(ok, dirs, moved, [&](int i) {
        const RayHit& h0 = hits[i];
        if (!clear[i] || h0.range <= 0) return false;
        const float t = caster.intersectTriangle(h0.mesh, h0.triangle, ok, dirs[i]);
        if (t <= 0) return false;
        moved[i] = h0;
        moved[i].range = t;
        return true;
      });
    }
    caster.castRays(ok, sdirs, max_range, moved_sub, true);
    captures[k] = {&moved_dirs[k - 1], &moved_hits[k - 1], &moved_sub_hits[k - 1], &moved_sub_dirs[k - 1], Rk};
  }

  // Multipath: from each pixel's surface point, secondary rays (cosine-distributed about its
  // normal) find the surfaces that light it indirectly; a surface the camera sees (and so the
  // emitter beside it lights) adds a return of amplitude rho_p rho_q cos_q / |q - o|^2 / N
  // over the path o -> q -> p -> o.
  const int paths = options_.multipath ? options_.multipath_samples : 0;
  thread_local std::vector<float> path_amplitude_tls, path_range_tls;
  std::vector<float>& path_amplitude = path_amplitude_tls;
  std::vector<float>& path_range = path_range_tls;
  if (paths > 0) {
    thread_local std::vector<Eigen::Vector3f> from_tls, towards_tls;
    thread_local std::vector<RayHit> bounce_tls;
    std::vector<Eigen::Vector3f>& from = from_tls;
    std::vector<Eigen::Vector3f>& towards = towards_tls;
    std::vector<RayHit>& bounce = bounce_tls;
    const std::size_t n = std::size_t(W) * H * paths;
    from.assign(n, origin);
    towards.assign(n, Eigen::Vector3f::UnitZ());
    tbb::parallel_for(0, H, [&](int v) {
      for (int u = 0; u < W; ++u) {
        const int i = v * W + u;
        const RayHit& h = hits[i];
        if (h.range <= 0) continue;
        const Eigen::Vector3f& dir = dirs0[i];
        Eigen::Vector3f nrm = h.normal.dot(dir) < 0 ? h.normal : Eigen::Vector3f(-h.normal);
        const Eigen::Vector3f a = (std::abs(nrm.x()) < 0.9f ? Eigen::Vector3f::UnitX() : Eigen::Vector3f::UnitY()).cross(nrm).normalized();
        const Eigen::Vector3f b = nrm.cross(a);
        const Eigen::Vector3f p = origin + h.range * dir + 1e-4f * nrm;
        for (int s = 0; s < paths; ++s) {
          const std::uint64_t key = splitmix64(frame_seed ^ 0x6d756c7469ULL ^ (std::uint64_t(i) * paths + s));
          const float r = std::sqrt(float(uniform01(key))), phi = float(2 * M_PI * uniform01(splitmix64(key)));
          const std::size_t j = std::size_t(i) * paths + s;
          from[j] = p;
          towards[j] = (r * std::cos(phi) * a + r * std::sin(phi) * b + std::sqrt(std::max(0.0f, 1 - r * r)) * nrm).normalized();
        }
      }
    });
    caster.castRays(from, towards, max_range, bounce);
    path_amplitude.assign(n, 0.0f);
    path_range.assign(n, 0.0f);
    const Eigen::Isometry3f T_cam_world = T_world_cam[0].inverse().cast<float>();
    tbb::parallel_for(0, H, [&](int v) {
      for (int u = 0; u < W; ++u) {
        const int i = v * W + u;
        if (hits[i].range <= 0) continue;
        const float rho_p = world.materials[hits[i].material].nir_reflectivity;
        for (int s = 0; s < paths; ++s) {
          const std::size_t j = std::size_t(i) * paths + s;
          const RayHit& q = bounce[j];
          if (q.range <= 0) continue;
          const Eigen::Vector3f qw = from[j] + q.range * towards[j];
          const Eigen::Vector3f qc = T_cam_world * qw;
          if (qc.z() <= 0.05f) continue;
          const Eigen::Vector2d px = K.project(qc.cast<double>());
          if (!inImage(px.x(), px.y(), W, H)) continue;
          const int pu = roundToInt(px.x()), pv = roundToInt(px.y());
          const float dist = qc.norm();
          if (pu < 0 || pv < 0 || pu >= W || pv >= H || std::abs(hits[pv * W + pu].range - dist) > 0.01f) continue;
          const Eigen::Vector3f to_emitter = (origin - qw) / dist;
          const float cos_q = std::abs(q.normal.dot(to_emitter));
          path_amplitude[j] = rho_p * world.materials[q.material].nir_reflectivity * cos_q / (dist * dist) / float(paths);
          path_range[j] = 0.5f * (dist + q.range + hits[i].range);
        }
      }
    });
  }

  // Interference: the amplitude each pixel's surface receives from the other units' emitters
  // (a shadow ray tells whether an emitter sees it), and one random phase per frame, unit and
  // frequency for the unlocked modulation.
  thread_local std::vector<float> foreign_tls;
  std::vector<float>& foreign = foreign_tls;
  const bool interfering = options_.interference && !other_emitters.empty();
  std::array<std::complex<double>, 3> foreign_phase{};
  if (interfering) {
    foreign.assign(std::size_t(W) * H, 0.0f);
    for (const Eigen::Vector3d& emitter : other_emitters) {
      const Eigen::Vector3f e = emitter.cast<float>();
      thread_local std::vector<Eigen::Vector3f> towards_tls;
      thread_local std::vector<RayHit> blocked_tls;
      std::vector<Eigen::Vector3f>& towards = towards_tls;
      std::vector<RayHit>& blocked = blocked_tls;
      towards.assign(std::size_t(W) * H, Eigen::Vector3f::UnitZ());
      tbb::parallel_for(0, H, [&](int v) {
        for (int u = 0; u < W; ++u) {
          const int i = v * W + u;
          if (hits[i].range <= 0) continue;
          const Eigen::Vector3f p = origin + hits[i].range * dirs0[i];
          towards[i] = (p - e).normalized();
        }
      });
      // From the one emitter towards each pixel's surface: 4 x 4 pixels to a packet.
      caster.castImage(e, towards, W, H, max_range * 2, blocked);
      tbb::parallel_for(0, H, [&](int v) {
        for (int u = 0; u < W; ++u) {
          const int i = v * W + u;
          if (hits[i].range <= 0) continue;
          const Eigen::Vector3f p = origin + hits[i].range * dirs0[i];
          const float distance = (p - e).norm();
          if (blocked[i].range <= 0 || std::abs(blocked[i].range - distance) > 0.005f) continue;  // in its shadow
          const float cos_e = std::abs(hits[i].normal.dot(towards[i]));
          foreign[i] += world.materials[hits[i].material].nir_reflectivity * cos_e / (distance * distance);
        }
      });
    }
    for (int k = 0; k < 3; ++k)
      foreign_phase[k] = std::polar(options_.interference_coherence,
                                    2 * M_PI * uniform01(splitmix64(frame_seed ^ 0x696e7466ULL ^ std::uint64_t(k))));
  }

  double f2 = 0;
  for (double f : kKinectFrequencies) f2 += f * f;
  const double sqrt_f2 = std::sqrt(f2);
  const double cos_max = std::cos(options_.max_incidence_deg * M_PI / 180);
  const double systematic_m =
      1e-3 * (options_.range_offset_mm +
              options_.temperature_drift_mm * std::exp(-(options_.powered_on_s + std::max(0.0, t)) / options_.warmup_tau_s));
  thread_local cv::Mat decoded_tls;
  cv::Mat& decoded = decoded_tls;
  decoded.create(H, W, CV_32FC1);
  decoded.setTo(0);
  // One pixel's depth as the device decodes it (0: no valid return).
  const auto decodePixel = [&](int i) -> float {
    const RayHit& centre = hits[i];
    if (centre.range <= 0) return 0.0f;
    const Eigen::Vector3f& dir = dirs0[i];
    const double cos_centre = std::abs(double(centre.normal.dot(dir)));
    // The pixel's returns, summed as phasors, each frequency from its own capture. One
    // return (most pixels) needs no sum: its phase is its range's, its amplitude its own,
    // and its range (`single`) is kept for the decode.
    double amplitude_sum = 0;
    std::array<double, 3> phase, magnitude, single;
    const int e = edge_index[i];
    bool one_return = e < 0;
    for (int k = 0; k < 3; ++k) {
      const Capture& c = captures[k];
      if (e < 0) {
        const RayHit& h = (*c.hits)[i];
        single[k] = h.range;
        if (k > 0 && c.hits == captures[0].hits) {  // the same return as the first capture's
          magnitude[k] = magnitude[0];
          continue;
        }
        const double cos_inc = std::abs(double(h.normal.dot((*c.dirs)[i])));
        const double a = h.range > 0 ? returnAmplitude(options_, world.materials[h.material], h.range, cos_inc) : 0.0;
        magnitude[k] = a;
        if (k == 0) amplitude_sum = a;
        continue;
      }
      // In single precision: phases of a few tens of radians keep a resolution of about
      // 1e-6 rad, well under a micrometre of range.
      float re = 0, im = 0;
      for (int q = 0; q < 4; ++q) {
        const RayHit& h = (*c.sub_hits)[e * 4 + q];
        if (h.range <= 0) continue;
        const double cos_inc = std::abs(double(h.normal.dot((*c.sub_dirs)[e * 4 + q])));
        const double a = 0.25 * returnAmplitude(options_, world.materials[h.material], h.range, cos_inc);
        const float ph = float(tofPhase(h.range, kKinectFrequencies[k]));
        re += float(a) * std::cos(ph);
        im += float(a) * std::sin(ph);
        if (k == 0) amplitude_sum += a;
      }
      phase[k] = std::atan2(im, re);
      magnitude[k] = std::sqrt(re * re + im * im);
    }
    // Another return joins: the single return becomes a phasor too.
    const auto toPhasors = [&] {
      if (!one_return) return;
      for (int k = 0; k < 3; ++k) phase[k] = tofPhase(single[k], kKinectFrequencies[k]);
      one_return = false;
    };
    if (paths > 0) {  // the indirect returns join each frequency's sum
      const std::size_t first = std::size_t(i) * paths;
      if (std::any_of(path_amplitude.begin() + first, path_amplitude.begin() + first + paths, [](float a) { return a > 0; }))
        toPhasors();
      for (int k = 0; k < 3 && !one_return; ++k) {
        std::complex<double> S = std::polar(magnitude[k], phase[k]);
        for (int s = 0; s < paths; ++s) {
          const std::size_t j = first + s;
          if (path_amplitude[j] > 0) S += std::polar(double(path_amplitude[j]), tofPhase(path_range[j], kKinectFrequencies[k]));
        }
        phase[k] = std::arg(S);
        magnitude[k] = std::abs(S);
      }
    }
    double ambient = options_.ambient_nir * world.materials[centre.material].nir_reflectivity;
    if (interfering && foreign[i] > 0) {
      toPhasors();
      ambient += foreign[i];
      for (int k = 0; k < 3; ++k) {
        const std::complex<double> S = std::polar(magnitude[k], phase[k]) + double(foreign[i]) * foreign_phase[k];
        phase[k] = std::arg(S);
        magnitude[k] = std::abs(S);
      }
    }
    const double amplitude = std::min({magnitude[0], magnitude[1], magnitude[2]});
    if (amplitude < options_.min_amplitude || amplitude_sum + ambient > options_.saturation_amplitude) return 0.0f;
    if (cos_centre < cos_max) return 0.0f;
    // Phase noise: Fankhauser's axial sigma on a reference target at this range and angle,
    // larger as the pixel's return is weaker than that target's (sigma_phase ~ 1 / amplitude).
    const double z_centre = centre.range * rays_cam_[i].z();
    const double sigma_ref = kinectAxialSigma(options_, z_centre, acosUnit(std::min(1.0, cos_centre)));
    const double a_ref = options_.reference_nir * cos_centre / (centre.range * centre.range);
    // Three normal deviates keyed by the pixel.
    std::array<double, 3> noise_rad{0.0, 0.0, 0.0};
    if (options_.noise) {
      const double scale = sigma_ref * 4 * M_PI * sqrt_f2 / kSpeedOfLight * a_ref;
      for (int k = 0; k < 3; ++k) {
        if (magnitude[k] <= 0) continue;
        double sigma_rad = scale / magnitude[k];
        if (ambient != 0) sigma_rad *= std::sqrt(1.0 + ambient / magnitude[k]);  // shot noise of the ambient light
        noise_rad[k] = sigma_rad * normalDeviate(frame_seed ^ (std::uint64_t(i) * 3 + k) * 0x9E3779B97F4A7C15ULL);
      }
    }
    TofDecoded d;
    bool decoded_pixel = false;
    if (one_return) {  // the noisy phases' ranges, without the search when they agree
      std::array<double, 3> noisy;
      for (int k = 0; k < 3; ++k) noisy[k] = single[k] + noise_rad[k] * wrapRange(kKinectFrequencies[k]) / (2 * M_PI);
      decoded_pixel = decodeTofRanges(noisy, options_.max_unwrap_residual_m, d);
      if (!decoded_pixel)
        for (int k = 0; k < 3; ++k) phase[k] = tofPhase(noisy[k], kKinectFrequencies[k]);
    } else {
      for (int k = 0; k < 3; ++k) phase[k] += noise_rad[k];
    }
    if (!decoded_pixel) d = decodeTofPhases(phase, options_.max_unwrap_residual_m);
    if (!d.valid) return 0.0f;
    double range = d.range_m + systematic_m;
    if (options_.wiggling_amplitude_mm > 0)  // (1e-3 A) sin(...), as the AVX2 decode computes it
      range += 1e-3 * options_.wiggling_amplitude_mm * std::sin(2 * M_PI * d.range_m / options_.wiggling_period_m);
    const double z = range * rays_cam_[i].z();
    if (z < options_.min_range_m || z > options_.max_range_m) return 0.0f;
    return static_cast<float>(z);
  };
#ifdef SCANBENCH_SENSOR_AVX2
  // Pixels with one return in each capture and no mirror lobe, four at a time where the CPU
  // has AVX2 (the same bits as decodePixel, which takes the others and the lanes the ranges'
  // shortcut leaves to the phase search).
  const bool simd = avx2Passes(options_) && paths == 0 && !interfering;
  PlainConstants pc{};
  std::vector<std::uint8_t> lobe;  // per material: a mirror lobe (those pixels take the scalar decode)
  if (simd) {
    pc.min_amplitude = options_.min_amplitude;
    pc.saturation_amplitude = options_.saturation_amplitude;
    pc.cos_max = cos_max;
    pc.ambient_nir = options_.ambient_nir;
    pc.a0 = options_.noise_a0_mm, pc.a1 = options_.noise_a1_mm, pc.a2 = options_.noise_a2_mm, pc.a3 = options_.noise_a3_mm;
    pc.reference_nir = options_.reference_nir;
    pc.sqrt_f2 = sqrt_f2;
    pc.max_residual_m = options_.max_unwrap_residual_m;
    pc.systematic_m = systematic_m;
    pc.min_range_m = options_.min_range_m, pc.max_range_m = options_.max_range_m;
    pc.wiggling_m = options_.wiggling_amplitude_mm > 0 ? 1e-3 * options_.wiggling_amplitude_mm : 0.0;
    pc.wiggling_period_m = options_.wiggling_period_m;
    for (int k = 0; k < 3; ++k) pc.wrap[k] = wrapRange(kKinectFrequencies[k]);
    pc.weight = tofRangeWeights().weight;
    pc.inv_weight_sum = tofRangeWeights().inv_weight_sum;
    pc.noise = options_.noise;
    for (const Material& m : world.materials) lobe.push_back(m.specular > 0);
  }
#else
  const bool simd = false;
#endif
  tbb::parallel_for(0, H, [&](int v) {
    float* out = decoded.ptr<float>(v);
    if (!simd) {
      for (int u = 0; u < W; ++u) out[u] = decodePixel(v * W + u);
      return;
    }
#ifdef SCANBENCH_SENSOR_AVX2
    PlainLanes lanes;
    int lane_u[4], n = 0;
    const auto flush = [&] {
      for (int j = n; j < 4; ++j) copyLane(lanes, 0, j);  // spare lanes repeat the first
      float z[4];
      const int search = decodePlainAvx2(lanes, pc, z);
      for (int j = 0; j < n; ++j) out[lane_u[j]] = (search >> j) & 1 ? decodePixel(v * W + lane_u[j]) : z[j];
      n = 0;
    };
    for (int u = 0; u < W; ++u) {
      const int i = v * W + u;
      const RayHit& centre = hits[i];
      bool plain = centre.range > 0 && edge_index[i] < 0;
      for (int k = 0; k < 3 && plain; ++k) {
        const RayHit& h = (*captures[k].hits)[i];
        plain = h.range > 0 && !lobe[h.material];
      }
      if (!plain) {
        out[u] = decodePixel(i);
        continue;
      }
      for (int k = 0; k < 3; ++k) {
        const RayHit& h = (*captures[k].hits)[i];
        lanes.range[k][n] = h.range;
        lanes.cos_inc[k][n] = std::abs(double(h.normal.dot((*captures[k].dirs)[i])));
        lanes.nir[k][n] = world.materials[h.material].nir_reflectivity;
        lanes.deviate[k][n] =
            options_.noise ? normalDeviate(frame_seed ^ (std::uint64_t(i) * 3 + k) * 0x9E3779B97F4A7C15ULL) : 0.0;
      }
      lanes.z_centre[n] = centre.range * rays_cam_[i].z();
      lanes.range2[n] = centre.range * centre.range;
      lanes.ray_z[n] = rays_cam_[i].z();
      lane_u[n++] = u;
      if (n == 4) flush();
    }
    if (n > 0) flush();
#endif
  });
  // The driver's bilateral filter: each valid pixel becomes the weighted mean of its valid 3 x 3
  // neighbours, weights exp(-d_px^2 / 2) exp(-dz^2 / (2 sigma^2)).
  if (options_.bilateral_filter) {
    thread_local cv::Mat smoothed_tls;
    cv::Mat& smoothed = smoothed_tls;
    decoded.copyTo(smoothed);
    const float inv2s2 = float(1.0 / (2 * options_.bilateral_sigma_m * options_.bilateral_sigma_m));
    tbb::parallel_for(0, H, [&](int v) {
      for (int u = 0; u < W; ++u) {
        const float z = decoded.at<float>(v, u);
        if (z <= 0) continue;
        float sum = 0, weight = 0;
        for (int dv = -1; dv <= 1; ++dv)
          for (int du = -1; du <= 1; ++du) {
            const int uu = u + du, vv = v + dv;
            if (uu < 0 || vv < 0 || uu >= W || vv >= H) continue;
            const float q = decoded.at<float>(vv, uu);
            if (q <= 0) continue;
            const float w = std::exp(-0.5f * float(du * du + dv * dv) - (q - z) * (q - z) * inv2s2);
            sum += w * q;
            weight += w;
          }
        smoothed.at<float>(v, u) = sum / weight;
      }
    });
    std::swap(decoded, smoothed);
  }
  // The driver's edge filter: at a jump in depth (the 3 x 3 neighbourhood spans more than
  // edge_jump_m), a pixel lying between its neighbours (some nearer, some farther by more than
  // 1 % or 5 mm) is a mixed return and is dropped. Steep but continuous surfaces stay.
  if (options_.edge_filter) {
    depth_m = cv::Mat(H, W, CV_32FC1, cv::Scalar(0));
    const float edge_jump_m = float(options_.edge_jump_m);
    const auto filterPixel = [&](int v, int u) {
      const float z = decoded.at<float>(v, u);
      if (z <= 0) return;
      const float tau = std::max(0.005f, 0.01f * z);
      bool nearer = false, farther = false;
      float lo = z, hi = z;
      for (int dv = -1; dv <= 1; ++dv)
        for (int du = -1; du <= 1; ++du) {
          const int uu = u + du, vv = v + dv;
          if ((du == 0 && dv == 0) || uu < 0 || vv < 0 || uu >= W || vv >= H) continue;
          const float q = decoded.at<float>(vv, uu);
          if (q <= 0) continue;
          nearer |= q < z - tau;
          farther |= q > z + tau;
          lo = std::min(lo, q), hi = std::max(hi, q);
        }
      const bool jump = hi - lo > edge_jump_m;
      if (!(jump && nearer && farther)) depth_m.at<float>(v, u) = z;
    };
    [[maybe_unused]] const bool simd_rows = avx2Passes(options_);
    tbb::parallel_for(0, H, [&](int v) {
      int u = 0;
#ifdef SCANBENCH_SENSOR_AVX2
      if (simd_rows && v > 0 && v + 1 < H && W > 9) {  // the interior eight pixels at a time
        const float* rows[3] = {decoded.ptr<float>(v - 1), decoded.ptr<float>(v), decoded.ptr<float>(v + 1)};
        const int u1 = 1 + (W - 2) / 8 * 8;
        filterPixel(v, 0);
        edgeFilterAvx2(rows, depth_m.ptr<float>(v), 1, u1, edge_jump_m);
        u = u1;
      }
#endif
      for (; u < W; ++u) filterPixel(v, u);
    });
  } else {
    decoded.copyTo(depth_m);  // the scratch stays with the thread
  }
}

cv::Mat KinectV2Model::renderColor(const RayCaster& caster, const World& world,
                                   const Eigen::Isometry3d& T_world_depth_open,
                                   const Eigen::Isometry3d& T_world_depth_close, std::uint64_t noise_seed,
                                   std::uint64_t frame_key) const {
  if (!options_.color.enabled) throw std::logic_error("renderColor: the color camera is disabled");
  const PinholeCamera& C = options_.color.intrinsics;
  const int W = C.width, H = C.height;
  const Eigen::Isometry3d T_depth_color = options_.color.T_depth_color();
  const Eigen::Isometry3d T_open = T_world_depth_open * T_depth_color;
  const Eigen::Isometry3d T_close = T_world_depth_close * T_depth_color;
  Eigen::Isometry3d T_mid = Eigen::Isometry3d::Identity();
  T_mid.linear() = Eigen::Quaterniond(T_open.linear()).slerp(0.5, Eigen::Quaterniond(T_close.linear())).toRotationMatrix();
  T_mid.translation() = 0.5 * (T_open.translation() + T_close.translation());
  const bool moving = !T_open.isApprox(T_close, 1e-12);
  const Eigen::Matrix3f R = T_mid.linear().cast<float>();
  const Eigen::Vector3f origin = T_mid.translation().cast<float>();
  const float max_range = float(options_.max_range_m * 1.5);
  // Rays where they change the image: one per 2 x 2 pixels (the even pixels), and one for each
  // other pixel whose four even neighbours are not on one smooth surface (edges, corners).
  // Elsewhere a pixel takes the mean of its even neighbours' color and image motion: at these
  // distances 2 pixels span about 1.3 mm, a third of the texture's finest cell, so the
  // interpolation is invisible while casting a quarter of the rays.
  const int W2 = (W + 1) / 2, H2 = (H + 1) / 2;
  struct Sample {
    Eigen::Vector3f p = Eigen::Vector3f::Zero();  // world point
    Eigen::Vector3f n = Eigen::Vector3f::Zero();  // unit normal
    float range = 0, texture = 1, cos_inc = 0;
    std::uint16_t material = 0;
  };
  thread_local std::vector<Eigen::Vector3f> dirs_tls;
  thread_local std::vector<RayHit> hits_tls;
  thread_local std::vector<Sample> coarse_tls;
  std::vector<Eigen::Vector3f>& dirs = dirs_tls;
  std::vector<RayHit>& hits = hits_tls;
  std::vector<Sample>& coarse = coarse_tls;
  dirs.resize(std::size_t(W2) * H2);
  tbb::parallel_for(0, H2, [&](int v2) {
    for (int u2 = 0; u2 < W2; ++u2)
      dirs[std::size_t(v2) * W2 + u2] = R * color_rays_cam_[std::size_t(2 * v2) * W + 2 * u2];
  });
  caster.castImage(origin, dirs, W2, H2, max_range, hits);
  // The geometry of a sample; its texture comes after, in batches (textureOf).
  const auto sample_of = [&](const RayHit& h, const Eigen::Vector3f& dir) {
    Sample smp;
    if (h.range <= 0) return smp;
    smp.range = h.range;
    smp.p = origin + h.range * dir;
    smp.n = h.normal;
    smp.material = h.material;
    smp.cos_inc = std::abs(h.normal.dot(dir));
    return smp;
  };
  // Albedo texture: 1 + contrast (0.6 fine + 0.4 coarse value noise), the fine octave seeded
  // by the material. Computed 64 samples at a time, eight points to a vector.
  const auto textureOf = [&](Sample* const* samples, int count) {
    constexpr int kBatch = 64;
    float x[kBatch], y[kBatch], z[kBatch], fine[kBatch], coarse_octave[kBatch];
    std::uint32_t seed_fine[kBatch], seed_coarse[kBatch];
    Sample* textured[kBatch];
    int n = 0;
    const auto flush = [&] {
      valueNoiseBatch(x, y, z, seed_fine, n, 1 / 0.004f, fine);
      valueNoiseBatch(x, y, z, seed_coarse, n, 1 / 0.015f, coarse_octave);
      for (int k = 0; k < n; ++k)
        textured[k]->texture =
            1.0f + world.materials[textured[k]->material].texture_contrast * (0.6f * fine[k] + 0.4f * coarse_octave[k]);
      n = 0;
    };
    for (int k = 0; k < count; ++k) {
      Sample& smp = *samples[k];
      if (smp.range <= 0 || world.materials[smp.material].texture_contrast == 0) continue;
      x[n] = smp.p.x(), y[n] = smp.p.y(), z[n] = smp.p.z();
      seed_fine[n] = 17 + 7919U * smp.material;
      seed_coarse[n] = 101;
      textured[n++] = &smp;
      if (n == kBatch) flush();
    }
    if (n > 0) flush();
  };
  // Each sample's color in linear light (albedo times texture, lit by the enclosure's LEDs
  // beside the camera) and its image motion over the exposure.
  const Eigen::Isometry3d T_open_world = T_open.inverse(), T_close_world = T_close.inverse();
  const auto shade = [&](const Sample& smp, cv::Vec3f& color, cv::Vec2f& image_motion) {
    image_motion = cv::Vec2f(0, 0);
    if (smp.range <= 0) {
      color = cv::Vec3f(0, 0, 0);
      return;
    }
    const Material& m = world.materials[smp.material];
    const float lit = (0.3f + 0.7f * smp.cos_inc) * smp.texture;
    color = cv::Vec3f(m.albedo_rgb[2] * lit, m.albedo_rgb[1] * lit, m.albedo_rgb[0] * lit);
    if (moving) {
      const Eigen::Vector3d p = smp.p.cast<double>();
      const Eigen::Vector3d a = T_open_world * p, b = T_close_world * p;
      if (a.z() > 0.05 && b.z() > 0.05) {
        const Eigen::Vector2d d = C.project(b) - C.project(a);
        if (d.allFinite() && d.cwiseAbs().maxCoeff() < 1e4)  // beyond a lens's turn: no blur
          image_motion = cv::Vec2f(float(d.x()), float(d.y()));
      }
    }
  };
  coarse.resize(dirs.size());
  thread_local std::vector<cv::Vec3f> coarse_color_tls;
  thread_local std::vector<cv::Vec2f> coarse_motion_tls;
  std::vector<cv::Vec3f>& coarse_color = coarse_color_tls;
  std::vector<cv::Vec2f>& coarse_motion = coarse_motion_tls;
  coarse_color.resize(dirs.size());
  coarse_motion.resize(dirs.size());
  tbb::parallel_for(0, H2, [&](int v2) {
    Sample* row[64];
    for (int u0 = 0; u0 < W2; u0 += 64) {
      const int count = std::min(64, W2 - u0);
      for (int k = 0; k < count; ++k) {
        const std::size_t j = std::size_t(v2) * W2 + u0 + k;
        coarse[j] = sample_of(hits[j], dirs[j]);
        row[k] = &coarse[j];
      }
      textureOf(row, count);
      for (int k = 0; k < count; ++k) {
        const std::size_t j = std::size_t(v2) * W2 + u0 + k;
        shade(coarse[j], coarse_color[j], coarse_motion[j]);
      }
    }
  });
  // Which odd pixels can be interpolated: those whose even neighbours are all valid samples of
  // one smooth surface (one material, normals within 37 deg, ranges within 4 mm or 1 %) with
  // the first of them. Per even sample, whether it is so with its right, lower and lower-right
  // neighbours (bits 0, 1, 2).
  const auto alike = [](const Sample& a, const Sample& b) {
    return a.range > 0 && b.range > 0 && b.material == a.material && b.n.dot(a.n) >= 0.8f &&
           std::abs(b.range - a.range) <= std::max(0.004f, 0.01f * a.range);
  };
  thread_local std::vector<std::uint8_t> smooth_tls;
  std::vector<std::uint8_t>& smooth = smooth_tls;
  smooth.resize(coarse.size());
  tbb::parallel_for(0, H2, [&](int v2) {
    for (int u2 = 0; u2 < W2; ++u2) {
      const std::size_t j = std::size_t(v2) * W2 + u2;
      const bool right = u2 + 1 < W2, below = v2 + 1 < H2;
      smooth[j] = std::uint8_t((right && alike(coarse[j], coarse[j + 1]) ? 1 : 0) |
                               (below && alike(coarse[j], coarse[j + W2]) ? 2 : 0) |
                               (right && below && alike(coarse[j], coarse[j + W2 + 1]) ? 4 : 0));
    }
  });
  // The sharp image and each pixel's image motion: even pixels their own sample's, odd pixels
  // between smooth neighbours the mean of theirs (the pixel sits midway between them), the
  // others from rays of their own.
  thread_local cv::Mat sharp_tls, motion_tls;
  thread_local std::vector<std::uint8_t> needs_ray_tls;
  cv::Mat& sharp = sharp_tls;
  cv::Mat& motion = motion_tls;
  std::vector<std::uint8_t>& needs_ray = needs_ray_tls;
  sharp.create(H + 1, W, CV_32FC3);  // a padding row for the blur's 4-float loads
  sharp.row(H).setTo(cv::Scalar::all(0));
  motion.create(H, W, CV_32FC2);
  needs_ray.resize(std::size_t(W) * H);  // every pixel is written below
  tbb::parallel_for(0, H, [&](int v) {
    cv::Vec3f* out = sharp.ptr<cv::Vec3f>(v);
    cv::Vec2f* mv = motion.ptr<cv::Vec2f>(v);
    std::uint8_t* ray = needs_ray.data() + std::size_t(v) * W;
    const int v2 = v / 2;
    const bool odd_v = v & 1;
    for (int u = 0; u < W; ++u) {
      const int u2 = u / 2;
      const bool odd_u = u & 1;
      const std::size_t j0 = std::size_t(v2) * W2 + u2;
      ray[u] = 0;
      if (!odd_u && !odd_v) {
        out[u] = coarse_color[j0];
        mv[u] = coarse_motion[j0];
        continue;
      }
      out[u] = cv::Vec3f(0, 0, 0);
      mv[u] = cv::Vec2f(0, 0);
      const std::uint8_t wanted = std::uint8_t((odd_u ? 1 : 0) | (odd_v ? 2 : 0) | (odd_u && odd_v ? 4 : 0));
      if ((smooth[j0] & wanted) != wanted) {  // also at the image's last row and column
        ray[u] = 1;
        continue;
      }
      std::size_t js[4];
      int count = 0;
      js[count++] = j0;
      if (odd_u) js[count++] = j0 + 1;
      if (odd_v) js[count++] = j0 + W2;
      if (odd_u && odd_v) js[count++] = j0 + W2 + 1;
      const float w = 1.0f / float(count);
      for (int k = 0; k < count; ++k) {
        out[u] += w * coarse_color[js[k]];
        mv[u] += w * coarse_motion[js[k]];
      }
    }
  });
  thread_local FlaggedCast refine_tls;
  FlaggedCast& refine = refine_tls;
  castFlagged(caster, origin, needs_ray, W, H, 8, [&](int i) { return Eigen::Vector3f(R * color_rays_cam_[i]); },
              max_range, refine);
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, refine.pixels.size(), 256), [&](const tbb::blocked_range<std::size_t>& r) {
    Sample batch[64];
    Sample* refs[64];
    for (std::size_t k0 = r.begin(); k0 < r.end(); k0 += 64) {
      const int count = int(std::min<std::size_t>(64, r.end() - k0));
      for (int k = 0; k < count; ++k) {
        batch[k] = sample_of(refine.hits[k0 + k], refine.dirs[k0 + k]);
        refs[k] = &batch[k];
      }
      textureOf(refs, count);
      for (int k = 0; k < count; ++k) {
        const int i = refine.pixels[k0 + k];
        shade(batch[k], sharp.ptr<cv::Vec3f>(i / W)[i % W], motion.ptr<cv::Vec2f>(i / W)[i % W]);
      }
    }
  });
  // Motion blur: a pixel integrates, over the exposure, the surface points passing through it:
  // those at q - (s - 1/2) d in the mid-exposure image, s in [0, 1].
  cv::Mat bgr(H, W, CV_8UC3);
  const std::uint64_t frame_seed = splitmix64(noise_seed ^ splitmix64(frame_key ^ 0xC0102ULL));
  const float sigma = float(options_.color.noise_dn);
  const float* base = sharp.ptr<float>(0);
  const float x_max = float(W - 2), y_max = float(H - 2);  // bilinear taps without clamping below these
  const std::size_t stride = sharp.step1();  // floats per row
  [[maybe_unused]] const bool simd_encode = avx2Passes(options_);
  tbb::parallel_for(0, H, [&](int v) {
    const cv::Vec2f* mv = motion.ptr<cv::Vec2f>(v);
    const float* s_row = sharp.ptr<float>(v);
    std::uint8_t* out = bgr.ptr<std::uint8_t>(v);
    // The row's blurred linear channels (interleaved, a float of padding for the last pixel's
    // 4-float store) and noise, encoded after.
    thread_local std::vector<float> row_linear_tls, row_noise_tls;
    row_linear_tls.resize(std::size_t(3) * W + 1);
    row_noise_tls.resize(std::size_t(W));
    float* row_linear = row_linear_tls.data();
    float* row_noise = row_noise_tls.data();
    for (int u = 0; u < W; ++u) {
      const float dx = mv[u][0], dy = mv[u][1];
      const float len = std::min(64.0f, std::max(std::abs(dx), std::abs(dy)));  // at most 64 samples
      __m128 linear = _mm_loadu_ps(s_row + 3 * u);  // lane 3 is the next float, unused
      if (len > 0.5f) {
        int n = int(len);  // ceil(len) samples, at most a pixel apart
        n = std::min(64, n + (float(n) < len));
        // Sample k at s_k = (k + 1/2) / n - 1/2 (midpoints of n equal parts): x_k = u - s_k dx,
        // stepping by dx / n.
        const float inv = 1.0f / float(n), step_x = dx * inv, step_y = dy * inv;
        float x = float(u) + 0.5f * (dx - step_x), y = float(v) + 0.5f * (dy - step_y);
        // Bilinear taps on the three channels at once (SSE2, part of x86-64): each load takes a
        // pixel and the next float, whose lane is dropped; the image has a padding row.
        __m128 sum = _mm_setzero_ps();
        const auto tap = [&](float cx, float cy, int x0, int y0) {
          const __m128 fx = _mm_set1_ps(cx - float(x0)), fy = _mm_set1_ps(cy - float(y0));
          const float* p0 = base + std::size_t(y0) * stride + 3 * x0;
          const float* p1 = p0 + stride;
          const __m128 a = _mm_loadu_ps(p0), b = _mm_loadu_ps(p0 + 3);
          const __m128 c = _mm_loadu_ps(p1), d = _mm_loadu_ps(p1 + 3);
          const __m128 top = _mm_add_ps(a, _mm_mul_ps(fx, _mm_sub_ps(b, a)));
          const __m128 bottom = _mm_add_ps(c, _mm_mul_ps(fx, _mm_sub_ps(d, c)));
          sum = _mm_add_ps(sum, _mm_add_ps(top, _mm_mul_ps(fy, _mm_sub_ps(bottom, top))));
        };
        const float x_last = x - float(n - 1) * step_x, y_last = y - float(n - 1) * step_y;
        // With a margin for the steps' rounding (under 0.01 px over 64 steps).
        const bool inside = std::min(x, x_last) >= 0.05f && std::max(x, x_last) < x_max - 0.05f &&
                            std::min(y, y_last) >= 0.05f && std::max(y, y_last) < y_max - 0.05f;
        for (int k = 0; k < n; ++k, x -= step_x, y -= step_y) {
          if (2 * k + 1 == n) {  // the middle sample of an odd count is the pixel itself
            sum = _mm_add_ps(sum, _mm_loadu_ps(s_row + 3 * u));
          } else if (inside) {  // no clamping: the whole path lies within the image
            tap(x, y, int(x), int(y));
          } else {
            const float cx = std::min(std::max(x, 0.0f), float(W - 1));
            const float cy = std::min(std::max(y, 0.0f), float(H - 1));
            tap(cx, cy, std::min(int(cx), W - 2), std::min(int(cy), H - 2));
          }
        }
        linear = _mm_mul_ps(sum, _mm_set1_ps(inv));
      }
      // Image noise: one normal deviate per pixel (sum of four 16-bit uniforms), luminance.
      float noise = 0;
      if (sigma > 0) {
        const std::uint64_t h = splitmix64(frame_seed ^ (std::uint64_t(v) * W + u) * 0x9E3779B97F4A7C15ULL);
        const float sum = float(int(h & 0xFFFF)) + float(int((h >> 16) & 0xFFFF)) + float(int((h >> 32) & 0xFFFF)) +
                          float(int(h >> 48));
        noise = sigma * (sum / 65536.0f - 2.0f) * 1.7320508f;
      }
      _mm_storeu_ps(row_linear + 3 * u, linear);  // its lane 3 is the next pixel's to write
      row_noise[u] = noise;
    }
    int u = 0;
#ifdef SCANBENCH_SENSOR_AVX2
    if (simd_encode)
      for (; u + 8 <= W; u += 8) encodeEightAvx2(row_linear + 3 * u, row_noise + u, out + 3 * u);
#endif
    for (; u < W; ++u) encodePixel(_mm_loadu_ps(row_linear + 3 * u), row_noise[u], out + 3 * u);
  });
  return bgr;
}

}  // namespace scanbench
