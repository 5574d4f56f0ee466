#include "sim/TimeOfFlight.hpp"

#include <cmath>
#include <limits>

namespace scanbench {

std::array<std::complex<double>, 3> tofPhasors(double range_m, double amplitude) {
  std::array<std::complex<double>, 3> p;
  for (int k = 0; k < 3; ++k)
    p[k] = std::polar(amplitude, 2 * M_PI * range_m / wrapRange(kKinectFrequencies[k]));
  return p;
}

TofDecoded decodeTofPhases(const std::array<double, 3>& phases, double max_residual_m) {
  std::array<double, 3> wrapped, range, weight;
  double weight_sum = 0;
  for (int k = 0; k < 3; ++k) {
    range[k] = wrapRange(kKinectFrequencies[k]);
    double f = std::fmod(phases[k], 2 * M_PI);
    if (f < 0) f += 2 * M_PI;
    wrapped[k] = f / (2 * M_PI) * range[k];
    weight[k] = kKinectFrequencies[k] * kKinectFrequencies[k];
    weight_sum += weight[k];
  }
  // The finest-but-one frequency (80 MHz) sets the candidates; the others follow each candidate
  // to their nearest wrap. 8 MHz is the frequencies' common divisor: 18.7 m unambiguous.
  const double unambiguous = kSpeedOfLight / (2 * 8e6);
  TofDecoded best;
  double best_cost = std::numeric_limits<double>::max();
  const int candidates = static_cast<int>(std::round(unambiguous / range[0]));
  for (int n = 0; n < candidates; ++n) {
    const double d0 = wrapped[0] + n * range[0];
    std::array<double, 3> d;
    double mean = 0;
    for (int k = 0; k < 3; ++k) {
      d[k] = k == 0 ? d0 : wrapped[k] + std::round((d0 - wrapped[k]) / range[k]) * range[k];
      mean += weight[k] * d[k];
    }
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
