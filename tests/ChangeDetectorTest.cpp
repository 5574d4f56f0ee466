// A raised spike is found where it was injected, and nothing is found when nothing changed.
#include <gtest/gtest.h>

#include <algorithm>

#include "TestWorlds.hpp"
#include "core/ChangeDetector.hpp"
#include "core/LodChangeDetector.hpp"
#include "core/PointMap.hpp"

namespace scanbench {
namespace {

/// Voxel map of a pass over `world` with true poses (registration is tested elsewhere).
std::vector<MapPoint> scan(const World& world, double x0, double x1, std::uint64_t noise_seed) {
  const RayCaster caster(world.mesh);
  const KinectV2Model sensor{KinectV2Options{}};
  const RigCalibration rig = testing::railRig(world);
  VoxelAccumulator acc(0.005);
  int k = 0;
  for (double x = x0; x <= x1 + 1e-9; x += 0.05, ++k) {
    const Eigen::Isometry3d T = testing::cartAt(world, x);
    const RigView v = makeRigView(testing::renderRig(world, caster, sensor, rig, T, k, noise_seed), rig, {});
    for (std::size_t c = 0; c < v.clouds.size(); ++c)
      acc.integrate(v.clouds[c], T * rig.cameras[c].T_cart_cam, 2);
  }
  return acc.points();
}

TEST(ChangeDetector, FindsRaisedSpikeAndNothingElse) {
  RailWorldOptions survey = testing::tinyTrack(2.5);
  RailWorldOptions inspection = survey;
  inspection.raised_spikes = {{2, 0, 0, 12.0}};  // tie 2, left rail, gauge side, 12 mm
  const World survey_world = buildRailWorld(survey);
  const World inspection_world = buildRailWorld(inspection);
  ASSERT_EQ(inspection_world.defects.size(), 1u);
  const Eigen::Vector3d truth = inspection_world.defects[0].position;

  const PointMap prior(scan(survey_world, 0.6, 1.9, 1));
  const auto detections = detectChanges(scan(inspection_world, 0.62, 1.92, 2), prior, {});
  ASSERT_EQ(detections.size(), 1u);
  EXPECT_LT((detections[0].position - truth).norm(), 0.02);
  EXPECT_NEAR(detections[0].height_m, 0.012, 0.004);
  EXPECT_EQ(detections[0].type, "raised_spike");

  // A second defect-free pass with fresh noise: no change at all.
  EXPECT_TRUE(detectChanges(scan(survey_world, 0.62, 1.92, 3), prior, {}).empty());
}

// Ours: distances beyond the level of detection, both ways: a raised spike and a missing one
// are found with the sign of the change, and a fresh defect-free pass gives nothing.
TEST(LodChangeDetector, FindsRaisedAndMissingSpikesAndNothingElse) {
  RailWorldOptions survey = testing::tinyTrack(2.5);
  RailWorldOptions inspection = survey;
  inspection.raised_spikes = {{2, 0, 0, 10.0}};  // tie 2, left rail, gauge side, 10 mm
  inspection.missing_spikes = {{3, 0, 0}};       // tie 3, left rail, gauge side
  const World survey_world = buildRailWorld(survey);
  const World inspection_world = buildRailWorld(inspection);
  ASSERT_EQ(inspection_world.defects.size(), 2u);

  const PointMap prior(scan(survey_world, 0.6, 1.9, 1));
  LodChangeStats stats;
  const auto detections = detectChangesLod(scan(inspection_world, 0.62, 1.92, 2), prior, {}, &stats);
  std::string found;
  for (const auto& d : detections)
    found += d.type + " at (" + std::to_string(d.position.x()) + ", " + std::to_string(d.position.y()) + ", " +
             std::to_string(d.position.z()) + ") " + std::to_string(d.height_m * 1e3) + " mm, " +
             std::to_string(d.points) + " points\n";
  ASSERT_EQ(detections.size(), 2u) << found;
  for (const auto& truth : inspection_world.defects) {
    const auto it = std::find_if(detections.begin(), detections.end(),
                                 [&](const Detection& d) { return (d.position - truth.position).norm() < 0.03; });
    ASSERT_NE(it, detections.end()) << truth.type;
    EXPECT_EQ(it->type, truth.type);
    if (truth.type == "raised_spike") {
      EXPECT_NEAR(it->height_m, 0.010, 0.003);
    } else {
      EXPECT_LT(it->height_m, -0.004);  // material gone: negative
    }
  }
  // The calibrated noise of one measurement and the level of detection it gives.
  EXPECT_GT(stats.noise_m, 1e-4);
  EXPECT_LT(stats.median_lod_m, 0.005);

  for (const auto& d : detectChangesLod(scan(survey_world, 0.62, 1.92, 3), prior, {}))
    ADD_FAILURE() << "no change, yet " << d.type << " at (" << d.position.transpose() << ") " << d.height_m * 1e3
                  << " mm, " << d.points << " points";
}

TEST(ChangeDetector, RejectsInvalidOptions) {
  ChangeDetectorOptions o;
  o.max_distance_m = o.min_distance_m / 2;
  std::string error;
  EXPECT_FALSE(o.IsValid(&error));
  LodChangeOptions lod;
  lod.confidence_z = 0;
  EXPECT_FALSE(lod.IsValid(&error));
  EXPECT_THROW(detectChangesLod({}, PointMap({}), lod), std::invalid_argument);
}

}  // namespace
}  // namespace scanbench
