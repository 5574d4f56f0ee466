#include "core/Roughness.hpp"

#include <Eigen/LU>
#include <cmath>
#include <stdexcept>
#include <unsupported/Eigen/MatrixFunctions>

namespace scanbench {

bool IriOptions::IsValid(std::string* error) const {
  if (!(speed_mps > 0 && smoothing_m >= 0 && initial_m >= 0)) {
    if (error) *error = "speed must be > 0, smoothing and initial lengths >= 0";
    return false;
  }
  return true;
}

GoldenCar goldenCar(double dx_m, double speed_mps) {
  // Golden car parameters per unit sprung mass (Sayers 1995, eq. 2-3).
  const double k1 = 653.0, k2 = 63.3, mu = 0.15, c = 6.0;
  Eigen::Matrix4d A;
  A << 0, 1, 0, 0,
       -k2, -c, k2, c,
       0, 0, 0, 1,
       k2 / mu, c / mu, -(k1 + k2) / mu, -c / mu;
  const Eigen::Vector4d B(0, 0, 0, k1 / mu);
  const double dt = dx_m / speed_mps;
  GoldenCar g;
  g.S = (A * dt).exp();
  // Input held constant over a step: P = A^-1 (S - I) B.
  g.P = A.inverse() * (g.S - Eigen::Matrix4d::Identity()) * B;
  return g;
}

double internationalRoughnessIndex(const std::vector<double>& z, double dx,
                                   const IriOptions& options) {
  std::string error;
  if (!options.IsValid(&error)) throw std::invalid_argument("IRI: " + error);
  if (!(dx > 0)) throw std::invalid_argument("IRI: sample spacing must be > 0");
  // Slope over the smoothing base: the slope of the 250 mm moving average.
  const int base = std::max(1, static_cast<int>(std::lround(options.smoothing_m / dx)));
  const int n = static_cast<int>(z.size()) - base;
  if (n < 2) throw std::invalid_argument("IRI: profile shorter than the smoothing base");
  std::vector<double> slope(n);
  for (int i = 0; i < n; ++i) slope[i] = (z[i + base] - z[i]) / (base * dx);
  // Initial state: the mean slope of the first 11 m, car at rest relative to it.
  const int init = std::min(static_cast<int>(std::lround(options.initial_m / dx)), static_cast<int>(z.size()) - 1);
  const double s0 = init > 0 ? (z[init] - z[0]) / (init * dx) : slope[0];
  Eigen::Vector4d x(s0, 0, s0, 0);
  const GoldenCar car = goldenCar(dx, options.speed_mps);
  double rectified = 0;
  for (int i = 0; i < n; ++i) {
    x = car.S * x + car.P * slope[i];
    rectified += std::abs(x(0) - x(2));
  }
  return 1000.0 * rectified / n;  // m/m -> m/km
}

}  // namespace scanbench
