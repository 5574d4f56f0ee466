// Road distresses from a map alone: a synthetic road with a known pothole, crack and gravel
// patch on an uneven surface is measured back, and an undamaged one gives nothing.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "core/RoadDistress.hpp"

namespace scanbench {
namespace {

struct Stone {
  Eigen::Vector2d xy;
  double radius, height;
};

/// A 6 x 2 m map at 5 mm with 0.7 mm of noise on a surface uneven by 3 mm (1.5 m waves) and a
/// 1 % grade; `damaged` adds a pothole (0.4 m across, 40 mm deep at x 1.5), a transverse crack
/// (10 mm wide, 15 mm deep, 0.8 m long at x 3) and loose gravel (r 0.3 m at x 4.5).
std::vector<MapPoint> makeRoad(bool damaged, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> noise(0.0, 7e-4);
  std::vector<Stone> stones;
  if (damaged) {
    std::uniform_real_distribution<double> u(-1, 1), h(0.005, 0.015), r(0.004, 0.008);
    while (stones.size() < 60) {
      const Eigen::Vector2d d(u(rng), u(rng));
      if (d.norm() <= 1) stones.push_back({Eigen::Vector2d(4.5, 0.3) + 0.3 * d, r(rng), h(rng)});
    }
  }
  std::vector<MapPoint> map;
  for (double x = 0.0025; x < 6; x += 0.005)
    for (double y = -0.9975; y < 1; y += 0.005) {
      double z = 0.01 * x + 0.003 * std::sin(2 * M_PI * x / 1.5) * std::cos(2 * M_PI * y / 3.0);
      if (damaged) {
        const double rp = std::hypot(x - 1.5, y + 0.4);
        if (rp < 0.2) z -= 0.04 * std::min(1.0, (0.2 - rp) / 0.03);  // walls 3 cm wide
        if (std::abs(x - 3.0) < 0.005 && std::abs(y - 0.5) < 0.4) z -= 0.015;
        for (const auto& s : stones)
          if (const double d = (Eigen::Vector2d(x, y) - s.xy).norm(); d < s.radius)
            z = std::max(z, 0.01 * x + s.height * std::sqrt(1 - d * d / (s.radius * s.radius)));
      }
      MapPoint p;
      p.position = Eigen::Vector3d(x, y, z + noise(rng)).cast<float>();
      p.normal = Eigen::Vector3f::UnitZ();
      p.observations = 10;
      map.push_back(p);
    }
  return map;
}

const Eigen::Vector3d kPlane(0.0, 0.01, 0.0);

TEST(RoadDistress, FindsThePotholeTheCrackAndTheGravel) {
  RoadDistressStats stats;
  const std::vector<Detection> found = detectRoadDistress(makeRoad(true, 1), kPlane, {}, &stats);
  ASSERT_EQ(found.size(), 3u);
  const Detection& pothole = found[0];
  EXPECT_EQ(pothole.type, "pothole");
  EXPECT_NEAR(pothole.position.x(), 1.5, 0.01);
  EXPECT_NEAR(pothole.position.y(), -0.4, 0.01);
  EXPECT_NEAR(pothole.height_m, -0.040, 0.003);
  EXPECT_NEAR(pothole.extent.x(), 0.4, 0.03);
  EXPECT_NEAR(pothole.area_m2, M_PI * 0.2 * 0.2, 0.15 * M_PI * 0.2 * 0.2);
  const Detection& crack = found[1];
  EXPECT_EQ(crack.type, "crack");
  EXPECT_EQ(crack.kind, "transverse");
  EXPECT_NEAR(crack.position.x(), 3.0, 0.01);
  EXPECT_NEAR(crack.position.y(), 0.5, 0.03);
  EXPECT_NEAR(crack.extent.x(), 0.8, 0.03);  // its length
  EXPECT_NEAR(crack.height_m, -0.015, 0.003);
  const Detection& gravel = found[2];
  EXPECT_EQ(gravel.type, "loose_gravel");
  EXPECT_NEAR(gravel.position.x(), 4.5, 0.05);
  EXPECT_NEAR(gravel.position.y(), 0.3, 0.05);
  EXPECT_GT(gravel.height_m, 0.010);
  EXPECT_GT(gravel.points, 40);  // stones counted
  // The uneven surface itself is followed by the reference: what is left is the noise.
  EXPECT_LT(stats.residual_rms_m, 4e-3);
}

TEST(RoadDistress, AnUndamagedUnevenRoadGivesNothing) {
  for (std::uint64_t seed : {2, 3, 4}) {
    RoadDistressStats stats;
    EXPECT_TRUE(detectRoadDistress(makeRoad(false, seed), kPlane, {}, &stats).empty()) << seed;
    EXPECT_LT(stats.residual_rms_m, 1e-3) << seed;
  }
}

TEST(RoadDistress, RejectsInvalidOptions) {
  RoadDistressOptions bad;
  bad.min_depth_m = 0;
  std::string error;
  EXPECT_FALSE(bad.IsValid(&error));
  EXPECT_NE(error.find("min_depth_m"), std::string::npos);
  EXPECT_THROW(detectRoadDistress({}, kPlane, bad), std::invalid_argument);
  EXPECT_TRUE(detectRoadDistress({}, kPlane, {}).empty());
}

}  // namespace
}  // namespace scanbench
