// The road world: ISO 8608 spectrum, potholes where the truth says, IRI of the true profiles.
#include <gtest/gtest.h>

#include <cmath>
#include <complex>
#include <limits>

#include "core/Roughness.hpp"
#include "scenes/RoadWorld.hpp"
#include "sim/RayCaster.hpp"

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

double correlation(const Eigen::VectorXd& a, const Eigen::VectorXd& b) {
  const Eigen::VectorXd da = a.array() - a.mean(), db = b.array() - b.mean();
  return da.dot(db) / std::sqrt(da.squaredNorm() * db.squaredNorm());
}

TEST(RoadWorld, SurfaceKeepsTheClassOnEveryLineAndLosesCoherenceAcross) {
  const double dx = 0.02;
  const int nx = 5001;  // 100 m
  for (std::uint64_t seed : {4, 5}) {
    // Straight across (no spread), every line is the one profile.
    const RoadSurface flat = iso8608Surface("B", 0.01, 10.0, 0.0, seed);
    const Eigen::MatrixXd z0 = flat.evaluate(0.0, dx, nx, {0.0, 1.3});
    const auto profile = iso8608Profile("B", 100.0, dx, 0.01, 10.0, seed);
    for (int i = 0; i < nx; i += 97) {
      EXPECT_NEAR(z0(i, 0), profile[i], 1e-12);
      EXPECT_NEAR(z0(i, 1), profile[i], 1e-12);
    }
    // Turned crests: each line along the road keeps the class's PSD ...
    const RoadSurface s = iso8608Surface("B", 0.01, 10.0, 45.0, seed);
    const Eigen::MatrixXd z = s.evaluate(0.0, dx, nx, {0.9, -0.9});
    for (int w = 0; w < 2; ++w) {
      const std::vector<double> line(z.col(w).data(), z.col(w).data() + nx);
      for (double n : {0.05, 0.5, 2.0})
        EXPECT_NEAR(psdAt(line, dx, n) / (iso8608Gd0("B") * std::pow(n / 0.1, -2.0)), 1.0, 0.05) << "n " << n;
    }
    // ... and the two wheel paths 1.8 m apart agree at wavelengths of 20 m and more, not at 1 m
    // and less.
    const Eigen::MatrixXd lo = iso8608Surface("B", 0.01, 0.05, 45.0, seed).evaluate(0.0, dx, nx, {0.9, -0.9});
    const Eigen::MatrixXd hi = iso8608Surface("B", 1.0, 10.0, 45.0, seed).evaluate(0.0, dx, nx, {0.9, -0.9});
    EXPECT_GT(correlation(lo.col(0), lo.col(1)), 0.9) << "seed " << seed;
    EXPECT_LT(std::abs(correlation(hi.col(0), hi.col(1))), 0.15) << "seed " << seed;
  }
}

TEST(RoadWorld, DistressesAreWhereTheTruthSays) {
  RoadWorldOptions o;
  o.length_m = 7;
  o.macrotexture_mm = 0;
  o.markings = false;
  o.cracks = {{"longitudinal", 1.0, 0.0, 1.5, 10.0, 20.0}, {"transverse", 4.0, 0.0, 2.0, 4.0, 10.0},
              {"alligator", 5.5, 0.9, 0.8, 3.0, 8.0}};
  o.gravel = {{3.5, -0.9, 0.2, 6000.0, 5.0, 20.0}};
  o.patches = {{2.8, 0.9, 1.0, 0.8, 5.0}};
  const World w = buildRoadWorld(o);
  ASSERT_EQ(w.defects.size(), 5u);
  const RayCaster caster(w.mesh);
  auto hit = [&](double x, double y) {
    return caster.castRayHit(Eigen::Vector3f(float(x), float(y), 1.0f), Eigen::Vector3f(0, 0, -1), 2.0f);
  };
  for (int c = 0; c < 2; ++c) {
    const TrueDefect& d = w.defects[c];
    EXPECT_EQ(d.type, "crack");
    // At the truth the ray goes down into the groove, onto crack material; 3 cm aside, the
    // surface is whole.
    const RayHit in = hit(d.position.x(), d.position.y());
    EXPECT_NEAR(1.0 - in.range, d.position.z(), 0.004) << d.kind;
    EXPECT_EQ(in.material, 3) << d.kind;  // crack
    const double ax = c == 0 ? 0.0 : 0.03, ay = c == 0 ? 0.03 : 0.0;
    const RayHit out = hit(d.position.x() + ax, d.position.y() + ay);
    EXPECT_NEAR(1.0 - out.range, d.position.z() - d.height_mm * 1e-3, 0.001) << d.kind;
  }
  EXPECT_EQ(w.defects[2].kind, "alligator");
  // The alligator area holds crack material in many places, on a 15 cm block pattern.
  int cracked = 0;
  for (double x = 5.2; x <= 5.8; x += 0.005) cracked += hit(x, 0.9).material == 3;
  EXPECT_GE(cracked, 3);
  // Gravel: stones stand on the surface over its disc.
  const TrueDefect& gravel = w.defects[3];
  EXPECT_EQ(gravel.type, "loose_gravel");
  int on_stone = 0, rays = 0;
  for (double dx = -0.15; dx <= 0.15; dx += 0.01)
    for (double dy = -0.15; dy <= 0.15; dy += 0.01, ++rays)
      on_stone += hit(gravel.position.x() + dx, gravel.position.y() + dy).material == 5;
  EXPECT_GT(on_stone, rays / 4);  // Poisson cover 1 - exp(-density x mean shadow of a stone)
  // The patch stands 5 mm proud; the left wheel path's truth profile rides over it.
  const TrueDefect& patch = w.defects[4];
  EXPECT_NEAR(1.0 - hit(patch.position.x(), patch.position.y()).range, patch.position.z(), 5e-4);
  RoadWorldOptions plain = o;
  plain.patches.clear();
  const World p = buildRoadWorld(plain);
  const std::size_t i = static_cast<std::size_t>(std::lround(2.8 / o.grid_dx_m));
  EXPECT_NEAR(w.road.z_left_m[i] - p.road.z_left_m[i], 0.005, 1e-9);
}

TEST(RoadWorld, TilesMakeUpTheRoad) {
  RoadWorldOptions o;
  o.length_m = 9;
  o.cracks = {{"transverse", 4.0, 0.0, 2.0, 6.0, 10.0}, {"longitudinal", 2.5, -0.5, 3.0, 4.0, 10.0}};
  o.gravel = {{6.0, 0.9, 0.3, 2000.0, 5.0, 20.0}};
  o.potholes = {{3.0, 0.9, 0.5, 40.0}};
  const World whole = buildRoadWorld(o);
  const double inf = std::numeric_limits<double>::infinity();
  const World a = buildRoadWorldTile(o, -inf, 4.0, false), b = buildRoadWorldTile(o, 4.0, 6.0, false),
              c = buildRoadWorldTile(o, 6.0, inf, false);
  EXPECT_TRUE(a.road.z_left_m.empty());  // profiles only when asked
  EXPECT_EQ(a.defects.size(), whole.defects.size());
  const RayCaster one(whole.mesh), many({&a.mesh, &b.mesh, &c.mesh});
  int differ = 0, hits = 0;
  for (double x = 0.0; x < 9.0; x += 0.007)
    for (double y = -1.7; y <= 1.7; y += 0.09) {
      const Eigen::Vector3f from(float(x), float(y), 1.0f), d = Eigen::Vector3f(0.2f, 0.1f, -1.0f).normalized();
      const RayHit p = one.castRayHit(from, d, 3.0f), q = many.castRayHit(from, d, 3.0f);
      hits += p.range > 0;
      differ += std::abs(p.range - q.range) > 1e-5f || p.material != q.material;
    }
  EXPECT_GT(hits, 40000);
  EXPECT_EQ(differ, 0);
}

}  // namespace
}  // namespace scanbench
