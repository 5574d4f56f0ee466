#pragma once
/// Counter-based random numbers: each draw is a pure function of a 64-bit key, so a pixel's
/// noise is the same on any thread count and in any order. splitmix64 mixes the key; normal
/// deviates come from Marsaglia and Tsang's ziggurat (J. Stat. Softw. 5(8), 2000), 128 layers,
/// where about 99 % of draws cost one table look-up and a multiply (no log, no sine).
#include <array>
#include <cmath>
#include <cstdint>
#include <cstdlib>

namespace scanbench {

/// Steele, Lea and Flood's splitmix64 finaliser: a bijection of 64-bit keys, well mixed.
inline std::uint64_t splitmix64(std::uint64_t x) {
  x += 0x9e3779b97f4a7c15ULL;
  x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ULL;
  x = (x ^ (x >> 27)) * 0x94d049bb133111ebULL;
  return x ^ (x >> 31);
}

/// Uniform in (0, 1) from the top 53 bits of a hash.
inline double uniform01(std::uint64_t h) { return ((h >> 11) + 0.5) * (1.0 / 9007199254740992.0); }

namespace detail {

/// The ziggurat's layers: k (acceptance bounds on |hz|), w (scale to x), f (the density at
/// each layer's edge).
struct ZigguratTables {
  std::array<std::uint32_t, 128> k{};
  std::array<double, 128> w{}, f{};
  static constexpr double kTail = 3.442619855899;  // the base layer's edge, r
  ZigguratTables() {
    const double m1 = 2147483648.0;  // 2^31
    const double v = 9.91256303526217e-3;  // each layer's area
    double d = kTail, t = d;
    const double q = v / std::exp(-0.5 * d * d);
    k[0] = static_cast<std::uint32_t>((d / q) * m1);
    k[1] = 0;
    w[0] = q / m1;
    w[127] = d / m1;
    f[0] = 1.0;
    f[127] = std::exp(-0.5 * d * d);
    for (int i = 126; i >= 1; --i) {
      d = std::sqrt(-2.0 * std::log(v / d + std::exp(-0.5 * d * d)));
      k[i + 1] = static_cast<std::uint32_t>((d / t) * m1);
      t = d;
      f[i] = std::exp(-0.5 * d * d);
      w[i] = d / m1;
    }
  }
};

inline const ZigguratTables kZiggurat{};

}  // namespace detail

/// A standard normal deviate keyed by `key`. Each attempt draws 64 fresh bits (splitmix64 of
/// the key and the attempt): 32 for the value, 7 independent ones for the layer, 24 for the
/// wedge test's uniform.
inline double normalDeviate(std::uint64_t key) {
  const detail::ZigguratTables& z = detail::kZiggurat;
  for (std::uint64_t attempt = 0;; ++attempt) {
    const std::uint64_t bits = splitmix64(key + attempt * 0xd1b54a32d192ed03ULL);
    const auto hz = static_cast<std::int32_t>(static_cast<std::uint32_t>(bits));
    const int iz = static_cast<int>((bits >> 32) & 127);
    const std::uint32_t magnitude = hz < 0 ? 0u - static_cast<std::uint32_t>(hz) : static_cast<std::uint32_t>(hz);
    const double x = hz * z.w[iz];
    if (magnitude < z.k[iz]) return x;  // inside the layer's rectangle
    const double u = ((bits >> 40) + 0.5) * (1.0 / 16777216.0);
    if (iz == 0) {  // the tail beyond r (Marsaglia's 1964 method)
      for (std::uint64_t j = 1;; ++j) {
        const std::uint64_t h = splitmix64(key ^ (attempt * 0x9e3779b97f4a7c15ULL + j * 0xbf58476d1ce4e5b9ULL));
        const double tx = -std::log(uniform01(h)) / detail::ZigguratTables::kTail;
        const double ty = -std::log(uniform01(splitmix64(h)));
        if (ty + ty >= tx * tx) return hz > 0 ? detail::ZigguratTables::kTail + tx : -detail::ZigguratTables::kTail - tx;
      }
    }
    if (z.f[iz] + u * (z.f[iz - 1] - z.f[iz]) < std::exp(-0.5 * x * x)) return x;  // under the wedge
  }
}

}  // namespace scanbench
