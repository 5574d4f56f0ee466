// The road world: ISO 8608 spectrum, potholes where the truth says, IRI of the true profiles.
#include <gtest/gtest.h>

#include <cmath>
#include <complex>

#include "core/Roughness.hpp"
#include "scenes/RoadWorld.hpp"

namespace scanbench {
namespace {

/// One-sided displacement PSD of z at frequency n (cycles/m) by a direct DFT over the record.
double psdAt(const std::vector<double>& z, double dx, double n) {
  std::complex<double> sum = 0;
  for (std::size_t i = 0; i < z.size() - 1; ++i)  // the last sample closes the period
    sum += z[i] * std::exp(std::complex<double>(0, -2 * M_PI * n * i * dx));
  const double length = (z.size() - 1) * dx;
  return 2.0 * std::norm(sum) * dx * dx / length;
}

TEST(RoadWorld, ProfileSpectrumFollowsIso8608) {
  for (std::uint64_t seed : {1, 2, 3}) {
    for (const char* cls : {"A", "C"}) {
      const auto z = iso8608Profile(cls, 100.0, 0.02, 0.01, 10.0, seed);
      const double gd0 = iso8608Gd0(cls);
      for (double n : {0.05, 0.1, 0.5, 2.0, 8.0}) {
        const double expected = gd0 * std::pow(n / 0.1, -2.0);
        EXPECT_NEAR(psdAt(z, 0.02, n) / expected, 1.0, 0.05) << cls << " n " << n << " seed " << seed;
      }
      // Outside the band there is nothing.
      EXPECT_LT(psdAt(z, 0.02, 12.0), 1e-6 * gd0);
    }
  }
  EXPECT_DOUBLE_EQ(iso8608Gd0("A"), 16e-6);
  EXPECT_DOUBLE_EQ(iso8608Gd0("C"), 256e-6);
  EXPECT_THROW(iso8608Gd0("I"), std::invalid_argument);
}

TEST(RoadWorld, RougherClassDoublesTheIri) {
  // Same phases, four times the PSD: twice the amplitude, twice the IRI.
  RoadWorldOptions o;
  o.length_m = 50;
  o.markings = false;
  o.iso_class = "B";
  const World b = buildRoadWorld(o);
  o.iso_class = "C";
  const World c = buildRoadWorld(o);
  EXPECT_NEAR(c.road.iri_left_m_per_km / b.road.iri_left_m_per_km, 2.0, 1e-9);
  EXPECT_NEAR(b.road.iri_left_m_per_km, internationalRoughnessIndex(b.road.z_left_m, o.grid_dx_m), 1e-12);
  EXPECT_EQ(b.road.segment_iri_left.size(), 5u);
}

TEST(RoadWorld, PotholeIsWhereTheTruthSays) {
  RoadWorldOptions o;
  o.length_m = 6;
  o.macrotexture_mm = 0;
  o.potholes = {{3.0, 0.9, 0.5, 60.0}};  // on the left wheel path
  const World w = buildRoadWorld(o);
  ASSERT_EQ(w.defects.size(), 1u);
  EXPECT_EQ(w.defects[0].type, "pothole");
  const std::size_t i = static_cast<std::size_t>(std::lround(3.0 / o.grid_dx_m));
  o.potholes.clear();
  const World flat = buildRoadWorld(o);
  // The wheel-path truth dips by the depth at the centre and not at all outside the rim.
  EXPECT_NEAR(flat.road.z_left_m[i] - w.road.z_left_m[i], 0.060, 1e-9);
  EXPECT_NEAR(flat.road.z_left_m[i + 30] - w.road.z_left_m[i + 30], 0.0, 1e-12);
  EXPECT_GT(w.road.iri_left_m_per_km, flat.road.iri_left_m_per_km);
  EXPECT_NEAR(w.road.iri_right_m_per_km, flat.road.iri_right_m_per_km, 1e-12);
  o.potholes = {{3.0, 0.9, 0.5, 160.0}};
  EXPECT_THROW(buildRoadWorld(o), std::invalid_argument);
}

}  // namespace
}  // namespace scanbench
