// A raised spike is found where it was injected, and nothing is found when nothing changed.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

#include "TestWorlds.hpp"
#include "core/MapBatches.hpp"
#include "core/ChangeDetector.hpp"
#include "core/LodChangeDetector.hpp"
#include "core/PointMap.hpp"
#include "core/PriorMap.hpp"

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

/// A flat voxel map on a 5 mm grid over [x0, x1) x [y0, y1), its heights from `height(x, y)`
/// (NaN: no point there), with a small deterministic roughness.
template <class Height>
std::vector<MapPoint> surface(double x0, double x1, double y0, double y1, Height height) {
  std::vector<MapPoint> out;
  int k = 0;
  for (double x = x0 + 0.0025; x < x1; x += 0.005)
    for (double y = y0 + 0.0025; y < y1; y += 0.005, ++k) {
      const double z = height(x, y);
      if (std::isnan(z)) continue;
      MapPoint m;
      m.position = Eigen::Vector3f(float(x), float(y), float(z + 0.0004 * std::sin(12.9898 * k)));
      m.normal = Eigen::Vector3f::UnitZ();
      m.observations = 10;
      m.spread_m = 0.0008f;
      out.push_back(m);
    }
  return out;
}

bool inBox(double x, double y, double x0, double x1, double y0, double y1) { return x >= x0 && x < x1 && y >= y0 && y < y1; }

// A strip neither run saw (a railhead saturating straight below the camera) does not hide a
// raised spike beside it; at the end of the map's footprint nothing is declared, and a spike
// split into two pieces is one detection.
TEST(LodChangeDetector, SharedHolesFootprintEndsAndFragments) {
  const double nan = std::nan("");
  // The ground at z = 0, a railhead 15 cm above it at y = 0.14-0.18 (changes up there are
  // objects on it, not spikes), and beside it a strip seen by neither run.
  auto strip = [](double y) { return y >= 0.10 && y < 0.14; };
  auto ground = [&](double y) { return strip(y) ? nan : y >= 0.14 && y < 0.18 ? 0.15 : 0.0; };
  const PointMap prior(surface(0.0, 1.0, 0.0, 0.4, [&](double, double y) { return ground(y); }));
  {
    const auto next = surface(0.0, 1.0, 0.0, 0.4, [&](double x, double y) {
      return inBox(x, y, 0.50, 0.52, 0.07, 0.09) ? 0.010 : ground(y);
    });
    const auto d = detectChangesLod(next, prior, {});
    ASSERT_EQ(d.size(), 1u);
    EXPECT_EQ(d[0].type, "raised_spike");
    EXPECT_NEAR(d[0].position.x(), 0.51, 0.005);
    EXPECT_NEAR(d[0].position.y(), 0.08, 0.005);
    EXPECT_NEAR(d[0].height_m, 0.010, 0.001);
  }
  {
    // The new run goes on past the map's end (x = 0.6), a bump just inside it: half of the new
    // run's points around the bump lie where the map has nothing, so it is not compared.
    const PointMap short_prior(surface(0.0, 0.6, 0.0, 0.4, [](double, double) { return 0.0; }));
    const auto next = surface(0.3, 1.0, 0.0, 0.4, [](double x, double y) {
      return inBox(x, y, 0.575, 0.595, 0.2, 0.22) ? 0.010 : 0.0;
    });
    for (const auto& d : detectChangesLod(next, short_prior, {}))
      ADD_FAILURE() << d.type << " at (" << d.position.transpose() << ")";
  }
  {
    // Two pieces whose points are 15 mm apart (more than the cluster link), 10 and 6 mm high,
    // and a third bump 15 cm away: two detections, the first 10 mm high.
    const auto next = surface(0.0, 1.0, 0.0, 0.4, [&](double x, double y) {
      if (inBox(x, y, 0.50, 0.52, 0.25, 0.27)) return 0.010;
      if (inBox(x, y, 0.53, 0.55, 0.25, 0.27)) return 0.006;
      return inBox(x, y, 0.70, 0.72, 0.25, 0.27) ? 0.008 : ground(y);
    });
    const auto d = detectChangesLod(next, prior, {});
    ASSERT_EQ(d.size(), 2u);
    EXPECT_NEAR(d[0].height_m, 0.010, 0.001);
    EXPECT_NEAR(d[0].position.x(), 0.525, 0.01);
    EXPECT_EQ(d[0].points, 32);
    EXPECT_EQ(d[0].type, "raised_spike");
    EXPECT_NEAR(d[1].height_m, 0.008, 0.001);
    LodChangeOptions apart;
    apart.fragment_link_m = 0;
    EXPECT_EQ(detectChangesLod(next, prior, apart).size(), 3u);
  }
}

// Material added counts where the map has surface behind it, seen from the inspection's
// cameras: above a bump on ground the survey saw, yes; where the survey's view was blocked (the
// map holds a hole right under the bump, its ring around still covering the cell), no.
TEST(LodChangeDetector, AddedMaterialMustHideTheMap) {
  const auto bump = [](double x, double y) { return inBox(x, y, 0.50, 0.52, 0.20, 0.22) ? 0.010 : 0.0; };
  const PointMap seen(surface(0.0, 1.0, 0.0, 0.4, [](double, double) { return 0.0; }));
  const PointMap shadowed(surface(0.0, 1.0, 0.0, 0.4, [](double x, double y) {
    return inBox(x, y, 0.50, 0.515, 0.20, 0.215) ? std::nan("") : 0.0;
  }));
  ChangeViewpoint above;  // 0.6 m up, looking down
  above.origin = Eigen::Vector3d(0.51, 0.21, 0.6);
  above.R_map_cam = Eigen::Vector3d(1, -1, -1).asDiagonal();
  const auto next = surface(0.0, 1.0, 0.0, 0.4, bump);
  EXPECT_EQ(detectChangesLod(next, seen, {}, nullptr, {above}).size(), 1u);
  EXPECT_EQ(detectChangesLod(next, shadowed, {}).size(), 1u);  // no viewpoints: not tested
  LodChangeStats st;
  EXPECT_EQ(detectChangesLod(next, shadowed, {}, &st, {above}).size(), 0u);
  EXPECT_EQ(st.unbacked, 1u);
  LodChangeOptions off;
  off.min_backed_fraction = 0;
  EXPECT_EQ(detectChangesLod(next, shadowed, off, nullptr, {above}).size(), 1u);
  // A camera that does not see the place leaves it untested.
  ChangeViewpoint away = above;
  away.origin.x() += 3.0;
  EXPECT_EQ(detectChangesLod(next, shadowed, {}, nullptr, {away}).size(), 1u);
}

// Where the runs overlap little, much of a run is seen by one frame: its mixed pixels and motion
// artifacts are not averaged, so places (3 x 3 cells of 2 cm) that only one frame of either run
// saw are not compared (min_frames); maps that do not count frames (0) are compared as before.
TEST(LodChangeDetector, VoxelsSeenInOneFrameAreNotCompared) {
  const auto flat = [](double, double) { return 0.0; };
  const auto bump = [](double x, double y) { return inBox(x, y, 0.50, 0.52, 0.20, 0.22) ? 0.010 : 0.0; };
  auto with_frames = [](std::vector<MapPoint> pts, std::uint32_t frames) {
    for (auto& m : pts) m.frames = frames;
    return pts;
  };
  const PointMap prior(with_frames(surface(0.0, 1.0, 0.0, 0.4, flat), 3));
  const PointMap prior_seen_once(with_frames(surface(0.0, 1.0, 0.0, 0.4, flat), 1));
  EXPECT_EQ(detectChangesLod(with_frames(surface(0.0, 1.0, 0.0, 0.4, bump), 2), prior, {}).size(), 1u);
  EXPECT_EQ(detectChangesLod(with_frames(surface(0.0, 1.0, 0.0, 0.4, bump), 1), prior, {}).size(), 0u);
  EXPECT_EQ(detectChangesLod(with_frames(surface(0.0, 1.0, 0.0, 0.4, bump), 2), prior_seen_once, {}).size(), 0u);
  EXPECT_EQ(detectChangesLod(with_frames(surface(0.0, 1.0, 0.0, 0.4, bump), 0), prior, {}).size(), 1u);
  // A spike's head may be in one frame's voxels alone (its pixels have few normals) while the
  // ground around it was seen in many: the place was seen, the head is compared.
  auto head_once = with_frames(surface(0.0, 1.0, 0.0, 0.4, bump), 3);
  for (auto& m : head_once)
    if (m.position.z() > 0.005f) m.frames = 1;
  EXPECT_EQ(detectChangesLod(head_once, prior, {}).size(), 1u);
  LodChangeOptions any;
  any.min_frames = 1;
  EXPECT_EQ(detectChangesLod(with_frames(surface(0.0, 1.0, 0.0, 0.4, bump), 1), prior, any).size(), 1u);
  any.min_frames = 0;
  std::string error;
  EXPECT_FALSE(any.IsValid(&error));
}

// Material gone must have been there: a surface the survey saw in one frame alone may be that
// frame's motion artifact (a phantom a later view sees through), so a bump gone from the map
// counts only where the map's voxels were seen by min_missing_frames frames or more.
TEST(LodChangeDetector, MaterialGoneMustHaveBeenSeenTwice) {
  const auto flat = [](double, double) { return 0.0; };
  const auto bump = [](double x, double y) { return inBox(x, y, 0.50, 0.52, 0.20, 0.22) ? 0.010 : 0.0; };
  auto with_frames = [](std::vector<MapPoint> pts, std::uint32_t frames, std::uint32_t bump_frames) {
    for (auto& m : pts) m.frames = m.position.z() > 0.005f ? bump_frames : frames;
    return pts;
  };
  const auto next = with_frames(surface(0.0, 1.0, 0.0, 0.4, flat), 3, 3);
  const auto gone = [&](std::uint32_t bump_frames, const LodChangeOptions& o) {
    const auto d = detectChangesLod(next, PointMap(with_frames(surface(0.0, 1.0, 0.0, 0.4, bump), 3, bump_frames)), o);
    return d.size() == 1 && d[0].height_m < 0;
  };
  EXPECT_TRUE(gone(2, {}));
  EXPECT_FALSE(gone(1, {}));
  LodChangeStats st;
  detectChangesLod(next, PointMap(with_frames(surface(0.0, 1.0, 0.0, 0.4, bump), 3, 1)), {}, &st);
  EXPECT_EQ(st.seen_once, 1u);
  EXPECT_TRUE(gone(0, {}));  // a map that does not count frames
  LodChangeOptions any;
  any.min_missing_frames = 1;
  EXPECT_TRUE(gone(1, any));
  // Material added is not held to it: its own frames stand (min_frames, the backing test).
  auto added = with_frames(surface(0.0, 1.0, 0.0, 0.4, bump), 3, 1);
  EXPECT_EQ(detectChangesLod(added, PointMap(with_frames(surface(0.0, 1.0, 0.0, 0.4, flat), 3, 3)), {}).size(), 1u);
}

// Material gone is evidence only where the inspection looked: its voxels must lie in view of
// min_missing_views of the new run's camera frames (on average), else the place is the edge of
// what the new run saw, where a surface the survey saw from further back can be absent from the
// new run's map without having gone.
TEST(LodChangeDetector, MaterialGoneMustHaveBeenInViewOfTheNewRun) {
  const auto flat = [](double, double) { return 0.0; };
  const auto bump = [](double x, double y) { return inBox(x, y, 0.50, 0.52, 0.20, 0.22) ? 0.010 : 0.0; };
  const auto next = surface(0.0, 1.0, 0.0, 0.4, flat);
  const PointMap prior(surface(0.0, 1.0, 0.0, 0.4, bump));
  ChangeViewpoint above;  // 0.6 m up, looking down at the bump
  above.origin = Eigen::Vector3d(0.51, 0.21, 0.6);
  above.R_map_cam = Eigen::Vector3d(1, -1, -1).asDiagonal();
  ChangeViewpoint away = above;  // the bump out of its view
  away.origin.x() += 3.0;
  const auto gone = [&](int seeing, int not_seeing, const LodChangeOptions& o, LodChangeStats* st = nullptr) {
    std::vector<ChangeViewpoint> vps(std::size_t(seeing), above);
    vps.insert(vps.end(), std::size_t(not_seeing), away);
    const auto d = detectChangesLod(next, prior, o, st, vps);
    return d.size() == 1 && d[0].height_m < 0;
  };
  EXPECT_TRUE(gone(4, 10, {}));
  LodChangeStats st;
  EXPECT_FALSE(gone(3, 10, {}, &st));
  EXPECT_EQ(st.unviewed, 1u);
  LodChangeOptions off;
  off.min_missing_views = 0;
  EXPECT_TRUE(gone(3, 10, off));
  EXPECT_TRUE(gone(0, 0, {}));  // no viewpoints: not tested
  // A viewpoint with the bump at the far corner of its view, near its maximum range, sees it as
  // one right above it does (a run's distant viewpoints are set aside by their reach).
  ChangeViewpoint corner = above;
  const double z = 0.98 * corner.max_range_m;
  corner.origin = Eigen::Vector3d(0.51 - 0.99 * corner.tan_half_x * z, 0.21 + 0.99 * corner.tan_half_y * z, 0.01 + z);
  std::vector<ChangeViewpoint> corners(4, corner);
  corners.insert(corners.end(), 1000, away);
  const auto seen_far = detectChangesLod(next, prior, {}, nullptr, corners);
  ASSERT_EQ(seen_far.size(), 1u);
  EXPECT_LT(seen_far[0].height_m, 0);
  corners.erase(corners.begin());
  EXPECT_TRUE(detectChangesLod(next, prior, {}, nullptr, corners).empty());
  // Material added is not held to it.
  const auto added = detectChangesLod(surface(0.0, 1.0, 0.0, 0.4, bump), PointMap(next), {}, nullptr, {above});
  ASSERT_EQ(added.size(), 1u);
  EXPECT_GT(added[0].height_m, 0);
  off.min_missing_views = -1;
  std::string error;
  EXPECT_FALSE(off.IsValid(&error));
}

// A surface seen in many frames straddles voxel layers: the few points that scatter into the
// layer above make voxels of their own, a few millimetres up. A patch of them is the noise's
// tail, no change; a bump whose top was seen in as few frames, with no surface just below it,
// is one.
TEST(LodChangeDetector, NoiseTailsOfASurfaceAreNoChange) {
  const auto flat = [](double, double) { return 0.0; };
  auto with_observations = [](std::vector<MapPoint> pts, std::uint32_t n) {
    for (auto& m : pts) m.observations = n;
    return pts;
  };
  const PointMap prior(with_observations(surface(0.0, 1.0, 0.0, 0.4, flat), 12));
  // The run: the same surface, and over 3 x 3 cm a layer of voxels 4.5 mm above it, each
  // averaged from a quarter of the points of the voxel below.
  std::vector<MapPoint> run = with_observations(surface(0.0, 1.0, 0.0, 0.4, flat), 12);
  for (const MapPoint& m : std::vector<MapPoint>(run))
    if (inBox(m.position.x(), m.position.y(), 0.50, 0.53, 0.20, 0.23)) {
      MapPoint t = m;
      t.position.z() += 0.0045f;
      t.observations = 3;
      run.push_back(t);
    }
  LodChangeOptions untested;
  untested.max_tail_fraction = 0;
  ASSERT_EQ(detectChangesLod(run, prior, untested).size(), 1u);  // beyond the LoD, were it not a tail
  LodChangeStats st;
  EXPECT_EQ(detectChangesLod(run, prior, {}, &st).size(), 0u);
  EXPECT_EQ(st.noise_tails, 1u);
  // A 5 mm bump over the same 3 x 3 cm, its top seen as rarely: there is no surface just below
  // it (the bump hides the ground), so it is a change.
  std::vector<MapPoint> bump = with_observations(
      surface(0.0, 1.0, 0.0, 0.4, [](double x, double y) { return inBox(x, y, 0.50, 0.53, 0.20, 0.23) ? 0.005 : 0.0; }), 12);
  for (auto& m : bump)
    if (m.position.z() > 0.003f) m.observations = 3;
  const auto found = detectChangesLod(bump, prior, {}, &st);
  ASSERT_EQ(found.size(), 1u);
  EXPECT_GT(found[0].height_m, 0.004);
  EXPECT_EQ(st.noise_tails, 0u);
}

// A long run compared a batch at a time as its map is finished finds what comparing it whole
// does: bumps inside a batch, bumps across two batches' edge (found once, by the batch that
// holds their centre), material gone; every point passes through once, and far fewer are held
// at a time than the run has.
TEST(MapBatcher, BatchesFindWhatTheWholeRunDoes) {
  const auto bumps = [](double x, double y) {
    for (double c : {0.51, 2.0, 3.5, 4.995})
      if (inBox(x, y, c - 0.01, c + 0.01, 0.20, 0.22)) return 0.010;
    return 0.0;
  };
  const auto was = [](double x, double y) { return inBox(x, y, 4.20, 4.23, 0.10, 0.13) ? 0.012 : 0.0; };
  const std::vector<MapPoint> prior_points = surface(0.0, 6.0, 0.0, 0.4, was);
  const std::vector<MapPoint> run = surface(0.0, 6.0, 0.0, 0.4, bumps);
  const auto whole = detectChangesLod(run, PointMap(prior_points), {});
  ASSERT_EQ(whole.size(), 5u);

  const PriorMap prior(prior_points);
  MapBatchOptions o;
  o.cell_m = 0.5, o.context_m = 0.25, o.batch_points = 15000;
  const auto detect = [&](const MapBatch& b) {
    Eigen::AlignedBox2d box = b.box;
    box.min().array() -= 0.5, box.max().array() += 0.5;
    return detectChangesLod(b.run, PointMap(prior.region(box)), {});
  };
  // The run's points come in x order, 0.25 m at a time, those 0.5 m behind the camera (the
  // limit: what is nearer may still change).
  const auto feed = [](MapBatcher& batcher, const std::vector<MapPoint>& points) {
    for (double x = 0.0; x < 6.0; x += 0.25) {
      std::vector<MapPoint> finished;
      for (const MapPoint& m : points)
        if (m.position.x() >= x && m.position.x() < x + 0.25) finished.push_back(m);
      batcher.add(finished);
      batcher.advance({Eigen::Vector3d(x + 0.75, 0.2, 1.0)}, 0.5);
    }
    batcher.finish();
  };
  std::size_t passed = 0;
  MapBatcher batcher(o, detect, [&](const std::vector<MapPoint>& own, const std::vector<Detection>&) { passed += own.size(); });
  feed(batcher, run);
  EXPECT_EQ(batcher.truncated(), 0u);
  EXPECT_EQ(passed, run.size());
  EXPECT_GE(batcher.batches(), 4u);
  EXPECT_LT(batcher.peakHeldPoints(), run.size() / 2);
  // The batches' detections, in x order, are the whole run's: type, points, place, height.
  const auto expect_whole = [](std::vector<Detection> found, const std::vector<Detection>& whole) {
    std::sort(found.begin(), found.end(), [](const Detection& a, const Detection& b) { return a.position.x() < b.position.x(); });
    ASSERT_EQ(found.size(), whole.size());
    for (std::size_t i = 0; i < found.size(); ++i) {
      EXPECT_EQ(found[i].type, whole[i].type) << i;
      EXPECT_LT((found[i].position - whole[i].position).norm(), 0.002) << i;
      EXPECT_NEAR(found[i].height_m, whole[i].height_m, 0.001) << i;
      EXPECT_EQ(found[i].points, whole[i].points) << i;
    }
  };
  expect_whole(batcher.detections(), whole);
  // A ridge 1.3 m long, longer than the context: the batch that reaches it first sees it to its
  // context's edge, puts its cells back, and the next batch sees it whole: one detection, the
  // whole run's. Without putting back, it is reported cut, and counted as such.
  const auto ridge = [](double x, double y) { return inBox(x, y, 2.6, 3.9, 0.20, 0.22) ? 0.010 : 0.0; };
  const std::vector<MapPoint> long_run = surface(0.0, 6.0, 0.0, 0.4, ridge);
  const auto whole_ridge = detectChangesLod(long_run, PointMap(prior_points), {});
  ASSERT_EQ(whole_ridge.size(), 2u);  // the ridge, and the material gone
  std::size_t ridge_passed = 0;
  MapBatcher ridges(o, detect, [&](const std::vector<MapPoint>& own, const std::vector<Detection>&) { ridge_passed += own.size(); });
  feed(ridges, long_run);
  EXPECT_EQ(ridge_passed, long_run.size());
  EXPECT_GE(ridges.deferredCells(), 1u);
  EXPECT_EQ(ridges.truncated(), 0u);
  expect_whole(ridges.detections(), whole_ridge);
  MapBatchOptions cut = o;
  cut.max_deferrals = 0;
  MapBatcher cut_ridges(cut, detect);
  feed(cut_ridges, long_run);
  EXPECT_EQ(cut_ridges.deferredCells(), 0u);
  EXPECT_GE(cut_ridges.truncated(), 1u);
  EXPECT_GT(cut_ridges.detections().size(), whole_ridge.size());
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
