#include "sim/TimeOfFlight.hpp"

#include <cmath>
#include <limits>

namespace scanbench {

std::array<std::complex<double>, 3> tofPhasors(double range_m, double amplitude) {
  std::array<std::complex<double>, 3> p;
  for (int k = 0; k < 3; ++k)
    p[k] = std::polar(amplitude, tofPhase(range_m, kKinectFrequencies[k]));
  return p;
}

TofDecoded decodeTofPhases(const std::array<double, 3>& phases, double max_residual_m) {
  std::array<double, 3> wrapped, range, weight;
  double weight_sum = 0;
  for (int k = 0; k < 3; ++k) {
    range[k] = wrapRange(kKinectFrequencies[k]);
    double f = phases[k] - 2 * M_PI * std::floor(phases[k] / (2 * M_PI));
    wrapped[k] = f / (2 * M_PI) * range[k];
    weight[k] = kKinectFrequencies[k] * kKinectFrequencies[k];
    weight_sum += weight[k];
  }
  // Coarse to fine: each wrap of the 16 MHz phase (9.4 m; two span the 18.7 m that 8 MHz, the
  // frequencies' common divisor, leaves unambiguous) places the 80 MHz wrap, which places the
  // 120 MHz one. The candidate whose three ranges agree best wins.
  TofDecoded best;
  double best_cost = std::numeric_limits<double>::max();
  const int coarse_wraps = static_cast<int>(std::round(kSpeedOfLight / (2 * 8e6) / range[1]));
  for (int n = 0; n < coarse_wraps; ++n) {
    std::array<double, 3> d;
    d[1] = wrapped[1] + n * range[1];
    d[0] = wrapped[0] + std::round((d[1] - wrapped[0]) / range[0]) * range[0];
    d[2] = wrapped[2] + std::round((d[0] - wrapped[2]) / range[2]) * range[2];
    double mean = 0;
    for (int k = 0; k < 3; ++k) mean += weight[k] * d[k];
    mean /= weight_sum;
    double cost = 0;
    for (int k = 0; k < 3; ++k) cost += weight[k] * (d[k] - mean) * (d[k] - mean);
    cost /= weight_sum;
    if (cost < best_cost) {
      best_cost = cost;
      best.range_m = mean;
      best.residual_m = std::sqrt(cost);
    }
  }
  best.valid = best.residual_m <= max_residual_m;
  if (!best.valid) best.range_m = 0.0;
  return best;
}

}  // namespace scanbench
