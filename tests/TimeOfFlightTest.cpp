// Continuous-wave ToF decoding: every range round-trips; mixed returns land in between. The
// sensor's keyed normal deviates are standard normal, tails included.
#include <gtest/gtest.h>

#include <cmath>

#include "sim/KeyedRandom.hpp"
#include "sim/TimeOfFlight.hpp"

namespace scanbench {
namespace {

std::array<double, 3> phasesOf(const std::array<std::complex<double>, 3>& p) {
  return {std::arg(p[0]), std::arg(p[1]), std::arg(p[2])};
}

TEST(TimeOfFlight, UnwrappingRoundTripsEveryRangeWithoutNoise) {
  // Every millimetre of the working range and beyond, up to the 18.7 m the three frequencies
  // resolve together.
  int failures = 0;
  for (double r = 0.3; r < 18.0; r += 0.001) {
    const TofDecoded d = decodeTofPhases(phasesOf(tofPhasors(r, 1.0)), 1e-4);
    failures += !d.valid || std::abs(d.range_m - r) > 1e-9;
  }
  EXPECT_EQ(failures, 0);
}

TEST(TimeOfFlight, MixedReturnsGiveAFlyingPixelBetweenThem) {
  // Half a pixel on a surface at 0.80 m, half on one at 0.95 m: the sum of their phasors
  // decodes to a range between the two (a flying pixel), not to either surface.
  auto a = tofPhasors(0.80, 1.0), b = tofPhasors(0.95, 1.0);
  std::array<std::complex<double>, 3> sum;
  for (int k = 0; k < 3; ++k) sum[k] = a[k] + b[k];
  const TofDecoded d = decodeTofPhases(phasesOf(sum), 0.05);
  ASSERT_TRUE(d.valid);
  EXPECT_GT(d.range_m, 0.81);
  EXPECT_LT(d.range_m, 0.94);
  // Far apart returns disagree between frequencies: no confident wrap count at all.
  auto c = tofPhasors(0.8, 1.0), e = tofPhasors(2.1, 1.0);
  for (int k = 0; k < 3; ++k) sum[k] = c[k] + e[k];
  EXPECT_GT(decodeTofPhases(phasesOf(sum), 0.0).residual_m, 0.01);
}

TEST(TimeOfFlight, PhaseNoiseTurnsIntoRangeNoiseOfTheFinestFrequencies) {
  // Equal phase noise on the three phases: the decoded range scatters as the f^2-weighted mean
  // predicts, sigma = sigma_phi c / (4 pi sqrt(sum f^2)).
  const double sigma_phi = 0.01, r = 1.2;
  double sum = 0, sum2 = 0;
  const int n = 20000;
  std::uint64_t state = 12345;
  auto gauss = [&] {
    auto u = [&] {
      state = state * 6364136223846793005ULL + 1442695040888963407ULL;
      return ((state >> 11) + 0.5) / 9007199254740992.0;
    };
    return std::sqrt(-2 * std::log(u())) * std::cos(2 * M_PI * u());
  };
  for (int i = 0; i < n; ++i) {
    std::array<double, 3> ph = phasesOf(tofPhasors(r, 1.0));
    for (double& p : ph) p += sigma_phi * gauss();
    const double d = decodeTofPhases(ph, 1.0).range_m;
    sum += d, sum2 += d * d;
  }
  const double mean = sum / n, sd = std::sqrt(sum2 / n - mean * mean);
  double f2 = 0;
  for (double f : kKinectFrequencies) f2 += f * f;
  EXPECT_NEAR(mean, r, 1e-4);
  EXPECT_NEAR(sd, sigma_phi * kSpeedOfLight / (4 * M_PI * std::sqrt(f2)), 0.03 * sd);
}

TEST(TimeOfFlight, KnownRangesDecodeAsTheirPhasesDo) {
  // Three ranges each capture saw (0.3-9 m, spread up to 10 cm by motion and noise): the
  // shortcut answers what the search over wrap counts answers from their phases, valid or not.
  std::uint64_t state = 99;
  auto u = [&] {
    state = state * 6364136223846793005ULL + 1442695040888963407ULL;
    return ((state >> 11) + 0.5) / 9007199254740992.0;
  };
  int decided = 0, valid = 0;
  for (int i = 0; i < 200000; ++i) {
    const double r = 0.3 + 8.6 * u(), spread = i % 2 ? 0.1 : 0.004;
    const std::array<double, 3> d = {r + spread * (u() - 0.5), r + spread * (u() - 0.5), r + spread * (u() - 0.5)};
    TofDecoded fast;
    if (!decodeTofRanges(d, 0.002, fast)) continue;
    ++decided;
    std::array<double, 3> phases;
    for (int k = 0; k < 3; ++k) phases[k] = tofPhase(d[k], kKinectFrequencies[k]);
    const TofDecoded full = decodeTofPhases(phases, 0.002);
    ASSERT_EQ(fast.valid, full.valid) << d[0] << " " << d[1] << " " << d[2];
    EXPECT_NEAR(fast.range_m, full.range_m, 1e-9);
    EXPECT_NEAR(fast.residual_m, full.residual_m, 1e-9);
    valid += fast.valid;
  }
  EXPECT_EQ(decided, 200000);
  EXPECT_GT(valid, 90000);    // the close triples
  EXPECT_LT(valid, 110000);  // not the spread ones
  // Spread wider, or out of [0, 9 m]: left to the search.
  TofDecoded out;
  EXPECT_FALSE(decodeTofRanges({1.0, 1.0, 1.2}, 0.002, out));
  EXPECT_FALSE(decodeTofRanges({9.5, 9.5, 9.5}, 0.002, out));
  EXPECT_FALSE(decodeTofRanges({-0.01, 0.0, 0.0}, 0.002, out));
}

TEST(KeyedRandom, NormalDeviatesAreStandardNormalTailsIncluded) {
  // 4M deviates of consecutive keys: moments, the distribution function at nine points, and
  // the tails beyond 3, 3.5 (past the ziggurat's base layer, r = 3.44) and 4 sigma.
  const int n = 4000000;
  double sum = 0, sum2 = 0, sum3 = 0, sum4 = 0;
  const std::array<double, 9> at = {-2.5, -1.5, -1.0, -0.5, 0.0, 0.5, 1.0, 1.5, 2.5};
  std::array<int, 9> below{};
  int beyond3 = 0, beyond35 = 0, beyond4 = 0;
  for (int i = 0; i < n; ++i) {
    const double x = normalDeviate(0x5eed0000ULL + std::uint64_t(i) * 0x9E3779B97F4A7C15ULL);
    sum += x, sum2 += x * x, sum3 += x * x * x, sum4 += x * x * x * x;
    for (std::size_t k = 0; k < at.size(); ++k) below[k] += x < at[k];
    beyond3 += std::abs(x) > 3.0;
    beyond35 += std::abs(x) > 3.5;
    beyond4 += std::abs(x) > 4.0;
  }
  const double mean = sum / n, var = sum2 / n - mean * mean;
  EXPECT_NEAR(mean, 0.0, 0.002);
  EXPECT_NEAR(var, 1.0, 0.003);
  EXPECT_NEAR(sum3 / n, 0.0, 0.01);
  EXPECT_NEAR(sum4 / n, 3.0, 0.03);
  for (std::size_t k = 0; k < at.size(); ++k)
    EXPECT_NEAR(double(below[k]) / n, 0.5 * std::erfc(-at[k] / std::sqrt(2.0)), 0.001) << "at " << at[k];
  // Expected counts 10,798, 1,861 and 253; each within about five standard deviations.
  EXPECT_NEAR(beyond3, n * std::erfc(3.0 / std::sqrt(2.0)), 500);
  EXPECT_NEAR(beyond35, n * std::erfc(3.5 / std::sqrt(2.0)), 220);
  EXPECT_NEAR(beyond4, n * std::erfc(4.0 / std::sqrt(2.0)), 80);
  // The same key, the same deviate.
  EXPECT_EQ(normalDeviate(12345), normalDeviate(12345));
}

}  // namespace
}  // namespace scanbench
