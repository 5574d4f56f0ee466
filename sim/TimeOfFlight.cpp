#include "sim/TimeOfFlight.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>

namespace scanbench {

std::array<std::complex<double>, 3> tofPhasors(double range_m, double amplitude) {
  std::array<std::complex<double>, 3> p;
  for (int k = 0; k < 3; ++k)
    p[k] = std::polar(amplitude, tofPhase(range_m, kKinectFrequencies[k]));
  return p;
}

namespace {

struct DecodeConstants {
  std::array<double, 3> range, inv_range, weight;
  double inv_weight_sum;
  int coarse_wraps;
  DecodeConstants() {
    double weight_sum = 0;
    for (int k = 0; k < 3; ++k) {
      range[k] = wrapRange(kKinectFrequencies[k]);
      inv_range[k] = 1.0 / range[k];
      weight[k] = kKinectFrequencies[k] * kKinectFrequencies[k];
      weight_sum += weight[k];
    }
    inv_weight_sum = 1.0 / weight_sum;
    coarse_wraps = static_cast<int>(std::round(kSpeedOfLight / (2 * 8e6) / range[1]));
  }
};

/// floor, and round as floor(x + 1/2) (halves up), without the library call: baseline x86-64
/// has no rounding instruction. |x| < 2^63.
inline double floorFast(double x) {
  const double t = static_cast<double>(static_cast<std::int64_t>(x));
  return t > x ? t - 1.0 : t;
}
inline double roundFast(double x) { return floorFast(x + 0.5); }

/// How well three unwrapped ranges agree: their f^2-weighted mean (into `mean`) and weighted
/// mean square deviation from it.
inline double agreement(const DecodeConstants& c, const std::array<double, 3>& d, double& mean) {
  mean = (c.weight[0] * d[0] + c.weight[1] * d[1] + c.weight[2] * d[2]) * c.inv_weight_sum;
  double cost = 0;
  for (int k = 0; k < 3; ++k) cost += c.weight[k] * (d[k] - mean) * (d[k] - mean);
  return cost * c.inv_weight_sum;
}

/// The decode's answer for the best candidate: valid where its ranges agree within the residual.
inline TofDecoded answer(double mean, double cost, double max_residual_m) {
  TofDecoded out;
  out.residual_m = std::sqrt(cost);
  out.valid = out.residual_m <= max_residual_m;
  out.range_m = out.valid ? mean : 0.0;
  return out;
}

}  // namespace

TofDecoded decodeTofPhases(const std::array<double, 3>& phases, double max_residual_m) {
  static const DecodeConstants c;
  std::array<double, 3> wrapped;
  for (int k = 0; k < 3; ++k) {
    const double turns = phases[k] * (0.5 / M_PI);
    wrapped[k] = (turns - floorFast(turns)) * c.range[k];
  }
  // Coarse to fine: each wrap of the 16 MHz phase (9.4 m; two span the 18.7 m that 8 MHz, the
  // frequencies' common divisor, leaves unambiguous) places the 80 MHz wrap, which places the
  // 120 MHz one. The candidate whose three ranges agree best wins.
  double best_mean = 0, best_cost = std::numeric_limits<double>::max();
  for (int n = 0; n < c.coarse_wraps; ++n) {
    std::array<double, 3> d;
    d[1] = wrapped[1] + n * c.range[1];
    d[0] = wrapped[0] + roundFast((d[1] - wrapped[0]) * c.inv_range[0]) * c.range[0];
    d[2] = wrapped[2] + roundFast((d[0] - wrapped[2]) * c.inv_range[2]) * c.range[2];
    double mean;
    const double cost = agreement(c, d, mean);
    if (cost < best_cost) best_cost = cost, best_mean = mean;
  }
  return answer(best_mean, best_cost, max_residual_m);
}

const TofRangeWeights& tofRangeWeights() {
  static const TofRangeWeights w = [] {
    const DecodeConstants c;
    return TofRangeWeights{c.weight, c.inv_weight_sum};
  }();
  return w;
}

bool decodeTofRanges(const std::array<double, 3>& d, double max_residual_m, TofDecoded& out) {
  static const DecodeConstants c;
  const double lo = std::min({d[0], d[1], d[2]}), hi = std::max({d[0], d[1], d[2]});
  if (!(lo >= 0 && hi <= 9.0 && hi - lo <= 0.1)) return false;
  double mean;
  const double cost = agreement(c, d, mean);
  out = answer(mean, cost, max_residual_m);
  return true;
}

}  // namespace scanbench
