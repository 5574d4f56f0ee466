#include "sim/ValueNoise.hpp"

#include "core/CpuFeatures.hpp"

#include <immintrin.h>

namespace scanbench {

namespace {

/// 32-bit integer hash (Wellons' lowbias32): cheap, well mixed.
inline std::uint32_t hash32(std::uint32_t x) {
  x ^= x >> 16;
  x *= 0x7feb352dU;
  x ^= x >> 15;
  x *= 0x846ca68bU;
  x ^= x >> 16;
  return x;
}

/// floor as an integer, without the library call (|x| < 2^31).
inline int floorToInt(float x) {
  const int t = int(x);
  return t - (float(t) > x);
}

constexpr std::uint32_t kPrimeX = 0x9E3779B1U, kPrimeY = 0x85EBCA77U, kPrimeZ = 0xC2B2AE3DU;
constexpr float kToUnit = 2.0f / 4294967296.0f;

#if defined(__x86_64__) && defined(__GNUC__)
#define SCANBENCH_VALUE_NOISE_AVX2 1

__attribute__((target("avx2"))) inline __m256i hash32x8(__m256i x) {
  x = _mm256_xor_si256(x, _mm256_srli_epi32(x, 16));
  x = _mm256_mullo_epi32(x, _mm256_set1_epi32(int(0x7feb352dU)));
  x = _mm256_xor_si256(x, _mm256_srli_epi32(x, 15));
  x = _mm256_mullo_epi32(x, _mm256_set1_epi32(int(0x846ca68bU)));
  return _mm256_xor_si256(x, _mm256_srli_epi32(x, 16));
}

/// float(h) of unsigned lanes, rounded once as the scalar conversion rounds: the two 16-bit
/// halves convert exactly, and their sum is rounded to nearest.
__attribute__((target("avx2"))) inline __m256 unsignedToFloat(__m256i h) {
  const __m256 hi = _mm256_cvtepi32_ps(_mm256_srli_epi32(h, 16));
  const __m256 lo = _mm256_cvtepi32_ps(_mm256_and_si256(h, _mm256_set1_epi32(0xFFFF)));
  return _mm256_add_ps(_mm256_mul_ps(hi, _mm256_set1_ps(65536.0f)), lo);
}

__attribute__((target("avx2"))) inline __m256 lerp8(__m256 a, __m256 b, __m256 w) {
  return _mm256_add_ps(a, _mm256_mul_ps(w, _mm256_sub_ps(b, a)));
}

__attribute__((target("avx2"))) void valueNoise8(const float* x, const float* y, const float* z,
                                                 const std::uint32_t* seed, float inv_cell, float* out) {
  const __m256 inv = _mm256_set1_ps(inv_cell);
  __m256 w[3];
  __m256i base = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(seed));
  const float* coords[3] = {x, y, z};
  const std::uint32_t primes[3] = {kPrimeX, kPrimeY, kPrimeZ};
  for (int a = 0; a < 3; ++a) {
    const __m256 q = _mm256_mul_ps(_mm256_loadu_ps(coords[a]), inv);
    const __m256i t = _mm256_cvttps_epi32(q);
    const __m256 tf = _mm256_cvtepi32_ps(t);
    // floor: one less where truncation went up (negative non-integers); the mask is -1 there.
    const __m256i fi = _mm256_add_epi32(t, _mm256_castps_si256(_mm256_cmp_ps(tf, q, _CMP_GT_OQ)));
    w[a] = _mm256_sub_ps(q, _mm256_cvtepi32_ps(fi));
    base = _mm256_add_epi32(base, _mm256_mullo_epi32(fi, _mm256_set1_epi32(int(primes[a]))));
  }
  // The scalar sum seed + (ix + dx) A + (iy + dy) B + (iz + dz) C, modulo 2^32, is the same as
  // base + dx A + dy B + dz C.
  __m256 corner[8];
  const __m256 one = _mm256_set1_ps(1.0f), scale = _mm256_set1_ps(kToUnit);
  for (int c = 0; c < 8; ++c) {
    const std::uint32_t offset = ((c & 1) ? kPrimeX : 0u) + (((c >> 1) & 1) ? kPrimeY : 0u) + ((c >> 2) ? kPrimeZ : 0u);
    const __m256i h = hash32x8(_mm256_add_epi32(base, _mm256_set1_epi32(int(offset))));
    corner[c] = _mm256_sub_ps(_mm256_mul_ps(unsignedToFloat(h), scale), one);
  }
  const __m256 x00 = lerp8(corner[0], corner[1], w[0]), x10 = lerp8(corner[2], corner[3], w[0]);
  const __m256 x01 = lerp8(corner[4], corner[5], w[0]), x11 = lerp8(corner[6], corner[7], w[0]);
  const __m256 y0 = lerp8(x00, x10, w[1]), y1 = lerp8(x01, x11, w[1]);
  _mm256_storeu_ps(out, lerp8(y0, y1, w[2]));
}

#endif

}  // namespace

float valueNoise(const Eigen::Vector3f& p, float inv_cell, std::uint32_t seed) {
  const float qx = p.x() * inv_cell, qy = p.y() * inv_cell, qz = p.z() * inv_cell;
  const int ix = floorToInt(qx), iy = floorToInt(qy), iz = floorToInt(qz);
  const float wx = qx - float(ix), wy = qy - float(iy), wz = qz - float(iz);
  const std::uint32_t base = seed + std::uint32_t(ix) * kPrimeX + std::uint32_t(iy) * kPrimeY + std::uint32_t(iz) * kPrimeZ;
  float corner[8];
  for (int c = 0; c < 8; ++c) {
    const std::uint32_t offset = ((c & 1) ? kPrimeX : 0u) + (((c >> 1) & 1) ? kPrimeY : 0u) + ((c >> 2) ? kPrimeZ : 0u);
    corner[c] = float(hash32(base + offset)) * kToUnit - 1.0f;
  }
  const float x00 = corner[0] + wx * (corner[1] - corner[0]), x10 = corner[2] + wx * (corner[3] - corner[2]);
  const float x01 = corner[4] + wx * (corner[5] - corner[4]), x11 = corner[6] + wx * (corner[7] - corner[6]);
  const float y0 = x00 + wy * (x10 - x00), y1 = x01 + wy * (x11 - x01);
  return y0 + wz * (y1 - y0);
}

bool valueNoiseUsesAvx2() {
#ifdef SCANBENCH_VALUE_NOISE_AVX2
  return cpuHasAvx2();
#else
  return false;
#endif
}

void valueNoiseBatch(const float* x, const float* y, const float* z, const std::uint32_t* seed, int n,
                     float inv_cell, float* out) {
  int i = 0;
#ifdef SCANBENCH_VALUE_NOISE_AVX2
  if (cpuHasAvx2())
    for (; i + 8 <= n; i += 8) valueNoise8(x + i, y + i, z + i, seed + i, inv_cell, out + i);
#endif
  for (; i < n; ++i) out[i] = valueNoise(Eigen::Vector3f(x[i], y[i], z[i]), inv_cell, seed[i]);
}

}  // namespace scanbench
