// IRI by the golden car against Sayers' published discretisation and against the car's own
// frequency response.
#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <cmath>
#include <complex>

#include "core/Roughness.hpp"

namespace scanbench {
namespace {

TEST(Roughness, StateTransitionMatchesSayers) {
  // Sayers 1995, table for 0.25 m steps: first row of the state transition matrix.
  const GoldenCar car = goldenCar(0.25);
  EXPECT_NEAR(car.S(0, 0), 0.9966071, 1e-7);
  EXPECT_NEAR(car.S(0, 1), 0.01091514, 1e-8);
  EXPECT_NEAR(car.S(0, 2), -0.002083274, 1e-9);
  EXPECT_NEAR(car.S(0, 3), 0.0003190145, 1e-10);
}

TEST(Roughness, FlatAndRampProfilesHaveZeroIri) {
  std::vector<double> flat(4000, 0.3), ramp(4000);
  for (std::size_t i = 0; i < ramp.size(); ++i) ramp[i] = 0.02 * i * 0.025;  // 2 % grade
  EXPECT_NEAR(internationalRoughnessIndex(flat, 0.025), 0.0, 1e-12);
  EXPECT_NEAR(internationalRoughnessIndex(ramp, 0.025), 0.0, 1e-9);
}

/// Steady-state |sprung - unsprung rate| / V for a sinusoidal profile, from the continuous
/// transfer function (independent of the discrete simulation).
double sinusoidIri(double amplitude_m, double wavelength_m, double smoothing_m) {
  const double k1 = 653.0, k2 = 63.3, mu = 0.15, c = 6.0, V = 80.0 / 3.6;
  const double w = 2 * M_PI * V / wavelength_m;  // rad/s
  const std::complex<double> s(0, w);
  // Unsprung and sprung responses to a unit profile displacement.
  const std::complex<double> ks = k2 + c * s;
  const std::complex<double> zs_over_zu = ks / (s * s + ks);
  const std::complex<double> zu = k1 / (mu * s * s + ks * (1.0 - zs_over_zu) + k1);
  const std::complex<double> zs = zs_over_zu * zu;
  // 250 mm moving average of a sinusoid: gain sinc.
  const double k = M_PI * smoothing_m / wavelength_m;
  const double smooth = std::sin(k) / k;
  const double rate_amplitude = std::abs(s * (zs - zu)) * amplitude_m * smooth / V;  // m/m
  return 1000.0 * rate_amplitude * 2.0 / M_PI;  // mean of |sin| = 2/pi
}

TEST(Roughness, SinusoidsMatchTheFrequencyResponse) {
  const double dx = 0.01;
  for (double wavelength : {1.0, 2.4, 5.0, 15.0}) {
    // 600 m holds a whole number of every wavelength, so the mean of the rectified response
    // is not biased by a partial period.
    std::vector<double> z(static_cast<std::size_t>(600.0 / dx));
    for (std::size_t i = 0; i < z.size(); ++i) z[i] = 0.005 * std::sin(2 * M_PI * i * dx / wavelength);
    const double expected = sinusoidIri(0.005, wavelength, 0.25);
    // The start-up transient fades within a few metres.
    EXPECT_NEAR(internationalRoughnessIndex(z, dx) / expected, 1.0, 0.01) << wavelength << " m";
  }
}

TEST(Roughness, ScalesLinearlyWithAmplitude) {
  std::vector<double> z(20000), z3(20000);
  for (std::size_t i = 0; i < z.size(); ++i) {
    z[i] = 0.002 * std::sin(0.7 * i * 0.025) + 0.001 * std::cos(3.1 * i * 0.025);
    z3[i] = 3 * z[i];
  }
  EXPECT_NEAR(internationalRoughnessIndex(z3, 0.025), 3 * internationalRoughnessIndex(z, 0.025), 1e-9);
}

}  // namespace
}  // namespace scanbench
