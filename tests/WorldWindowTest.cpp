// The world window: tiles around the cart, built as it moves and dropped behind it.
#include <gtest/gtest.h>

#include "scenes/RailWorld.hpp"
#include "sim/WorldWindow.hpp"

namespace scanbench {
namespace {

TEST(WorldWindow, HoldsTheTilesInReachAndCastsLikeTheWholeWorld) {
  RailWorldOptions o;
  o.length_m = 50.0;
  o.seed = 21;
  o.ballast_stones_per_m2 = 300;
  o.alignment.curves = {{10.0, 5.0, 10.0, 80.0, 30.0}};
  const World whole = buildRailWorld(o);
  const RayCaster all(whole.mesh);
  WorldWindow window = WorldWindow::rail(o);  // 20 m tiles, 8 m reach
  EXPECT_EQ(window.world().defects.size(), whole.defects.size());
  EXPECT_TRUE(window.world().mesh.triangles.empty());
  std::size_t built = 0;
  for (double station : {0.0, 12.0, 25.0, 45.0}) {
    window.moveTo(station);
    EXPECT_LE(window.tiles(), 2u) << station;  // 16 m of reach never spans three 20 m tiles
    EXPECT_GE(window.trianglesBuilt(), built);
    built = window.trianglesBuilt();
    // Within reach, rays see exactly what they see in the whole world.
    int differ = 0, hits = 0;
    for (double s = station - 4.0; s <= station + 4.0; s += 0.05)
      for (double y = -1.5; y <= 1.5; y += 0.1) {
        const Eigen::Vector3f from = whole.rail.alignment.toWorld({s, y, 0.8}).cast<float>();
        const Eigen::Vector3f d(0.1f, -0.3f, -1.0f);
        const RayHit a = all.castRayHit(from, d.normalized(), 4.5f);
        const RayHit b = window.caster().castRayHit(from, d.normalized(), 4.5f);
        hits += a.range > 0;
        differ += std::abs(a.range - b.range) > 1e-5f || a.material != b.material;
      }
    EXPECT_GT(hits, 1000) << station;
    EXPECT_EQ(differ, 0) << station;
  }
  // Every tile of the track was built once on the way: the whole world's triangles, and the
  // few end caps of the cuts.
  EXPECT_GE(window.trianglesBuilt(), whole.mesh.triangles.size());
  EXPECT_LT(window.trianglesBuilt(), whole.mesh.triangles.size() + 2000);
}

TEST(WorldWindow, ShortTrackIsOneTile) {
  RailWorldOptions o;
  o.length_m = 6.0;
  WorldWindow window = WorldWindow::rail(o);
  window.moveTo(3.0);
  EXPECT_EQ(window.tiles(), 1u);
  EXPECT_EQ(window.trianglesBuilt(), buildRailWorld(o).mesh.triangles.size());
  WorldWindowOptions bad;
  bad.tile_m = 12.5;
  EXPECT_THROW(WorldWindow::rail(o, bad), std::invalid_argument);
}

}  // namespace
}  // namespace scanbench
