// The rail world by its published dimensions, and defect injection.
#include <gtest/gtest.h>

#include <algorithm>
#include <Eigen/Eigenvalues>
#include <limits>
#include <set>

#include "scenes/RailProfile.hpp"
#include "scenes/RailWorld.hpp"
#include "scenes/MeshShapes.hpp"
#include "sim/RayCaster.hpp"

namespace scanbench {
namespace {

struct Extent {
  double width, height;
};
Extent extentOf(const RailProfile& p) {
  double y0 = 1e9, y1 = -1e9, z0 = 1e9, z1 = -1e9;
  for (const auto& v : p.vertices) {
    y0 = std::min(y0, v.x()), y1 = std::max(y1, v.x());
    z0 = std::min(z0, v.y()), z1 = std::max(z1, v.y());
  }
  return {y1 - y0, z1 - z0};
}

double widthAt(const RailProfile& p, double z) {
  // Width of the section at height z (largest |y| of edges crossing z, times two).
  double w = 0;
  const auto& v = p.vertices;
  for (std::size_t i = 0; i < v.size(); ++i) {
    const auto& a = v[i];
    const auto& b = v[(i + 1) % v.size()];
    if ((a.y() - z) * (b.y() - z) > 0 || a.y() == b.y()) continue;
    const double s = (z - a.y()) / (b.y() - a.y());
    w = std::max(w, 2 * std::abs(a.x() + s * (b.x() - a.x())));
  }
  return w;
}

TEST(RailProfile, PublishedDimensions) {
  const RailProfile p = makeRailProfile("115RE");
  const Extent e = extentOf(p);
  EXPECT_NEAR(e.height, 0.16828, 1e-6);
  EXPECT_NEAR(e.width, 0.13970, 1e-6);               // base
  EXPECT_NEAR(widthAt(p, 0.16828 - 0.02), 0.06906, 0.003);  // head, below the corner radius
  EXPECT_NEAR(widthAt(p, 0.08), 0.01588, 1e-6);      // web
  const RailProfile q = makeRailProfile("136RE");
  EXPECT_NEAR(extentOf(q).height, 0.18574, 1e-6);
  EXPECT_NEAR(extentOf(q).width, 0.15240, 1e-6);
  EXPECT_THROW(makeRailProfile("90AS"), std::invalid_argument);
}

TEST(MeshShapes, TriangulatesTheRailSection) {
  const RailProfile p = makeRailProfile("115RE");
  const auto tris = triangulatePolygon(p.vertices);
  ASSERT_EQ(tris.size(), p.vertices.size() - 2);
  double area = 0, polygon_area = 0;
  for (const auto& t : tris) {
    const Eigen::Vector2d a = p.vertices[t[0]], b = p.vertices[t[1]], c = p.vertices[t[2]];
    const double cross = (b - a).x() * (c - a).y() - (b - a).y() * (c - a).x();
    EXPECT_GT(cross, 0);  // every ear keeps the polygon's orientation
    area += cross / 2;
  }
  for (std::size_t i = 0; i < p.vertices.size(); ++i) {
    const auto& a = p.vertices[i];
    const auto& b = p.vertices[(i + 1) % p.vertices.size()];
    polygon_area += (a.x() * b.y() - b.x() * a.y()) / 2;
  }
  EXPECT_NEAR(area, polygon_area, 1e-12);
  // 115RE is 115 lb/yd: 57.0 kg/m of steel (7850 kg/m^3) -> 72.6 cm^2.
  EXPECT_NEAR(polygon_area, 72.6e-4, 72.6e-4 * 0.08);
}

TEST(RailWorld, GeometryAndRaisedSpikeTruth) {
  RailWorldOptions o;
  o.length_m = 6.0;
  o.seed = 3;
  o.rail_cant_n = 0;  // upright rails: head centres a gauge plus a head width apart
  const World plain = buildRailWorld(o);
  EXPECT_NEAR(plain.rail.rail_center_y_m[0] - plain.rail.rail_center_y_m[1], 1.435 + 0.06906, 1e-9);
  ASSERT_GE(plain.rail.tie_x_m.size(), 11u);
  for (std::size_t i = 1; i < plain.rail.tie_x_m.size(); ++i)
    EXPECT_NEAR(plain.rail.tie_x_m[i] - plain.rail.tie_x_m[i - 1], 19.5 * 0.0254, 0.021);
  EXPECT_TRUE(plain.defects.empty());
  EXPECT_EQ(plain.mesh.materials.size(), plain.mesh.triangles.size());

  o.raised_spikes = {{3, 1, 0, 25.0}};
  const World raised = buildRailWorld(o);
  ASSERT_EQ(raised.defects.size(), 1u);
  const TrueDefect& d = raised.defects[0];
  EXPECT_EQ(d.type, "raised_spike");
  EXPECT_NEAR(d.position.x(), raised.rail.tie_x_m[3] - 0.045, 1e-9);
  // Right rail (y < 0), gauge side (towards the track centre), just off the rail base.
  EXPECT_GT(d.position.y(), raised.rail.rail_center_y_m[1] + 0.06);
  EXPECT_LT(d.position.y(), raised.rail.rail_center_y_m[1] + 0.10);
  // Same seed, same world except the raised spike: equal triangle counts, moved vertices.
  EXPECT_EQ(raised.mesh.triangles.size(), plain.mesh.triangles.size());
  std::size_t moved = 0;
  for (std::size_t i = 0; i < plain.mesh.vertices.size(); ++i)
    moved += (raised.mesh.vertices[i] - plain.mesh.vertices[i]).norm() > 1e-6;
  EXPECT_EQ(moved, 16u);  // shank and head boxes, 8 vertices each

  o.raised_spikes = {{999, 0, 0, 10.0}};
  EXPECT_THROW(buildRailWorld(o), std::invalid_argument);
}

TEST(RailWorld, CurvedTrackKeepsItsCrossSection) {
  RailWorldOptions o;
  o.length_m = 30.0;
  o.seed = 4;
  o.ballast_stones_per_m2 = 0;
  o.raised_spikes = {{20, 0, 1, 15.0}, {40, 1, 0, 20.0}};
  o.railhead_objects = {{12.0, 0, 40.0}};
  const World straight = buildRailWorld(o);
  o.alignment.curves = {{3.0, 8.0, 10.0, 50.0, 80.0}};
  o.alignment.grade_percent = 1.5;
  const World curved = buildRailWorld(o);
  const TrackAlignment& A = curved.rail.alignment;
  ASSERT_FALSE(A.identity());
  // Truth moves with the geometry: each defect is the straight track's, mapped by the alignment.
  ASSERT_EQ(curved.defects.size(), straight.defects.size());
  for (std::size_t i = 0; i < curved.defects.size(); ++i)
    EXPECT_LT((curved.defects[i].position - A.toWorld(straight.defects[i].position)).norm(), 1e-4);
  // Every rail vertex of the head, taken back into track coordinates at its own station, lies
  // outside the gauge (measured at the head's widest point) and under the crown: gauge and
  // rail height hold along the curve.
  const RailGeometry& g = curved.rail;
  double inner[2] = {1e9, 1e9}, top[2] = {-1e9, -1e9};
  for (std::size_t t = 0; t < curved.mesh.triangles.size(); ++t) {
    if (curved.mesh.materials[t] != kRailHead && curved.mesh.materials[t] != kRailWeb) continue;
    for (int k = 0; k < 3; ++k) {
      const Eigen::Vector3d v = curved.mesh.vertices[curved.mesh.triangles[t][k]].cast<double>();
      const double s = A.station(v);
      if (s < 0.5 || s > o.length_m - 0.5) continue;
      const Eigen::Vector3d local = A.T_world_track(s).inverse() * v;
      if (local.z() < g.rail_top_z_m - 0.05) continue;  // the head only
      const int r = local.y() > 0 ? 0 : 1;
      inner[r] = std::min(inner[r], std::abs(local.y()));
      top[r] = std::max(top[r], local.z());
    }
  }
  for (int r = 0; r < 2; ++r) {
    EXPECT_NEAR(2 * inner[r], o.gauge_m, 2e-4) << "rail " << r;
    EXPECT_NEAR(top[r], g.rail_top_z_m, 2e-4) << "rail " << r;
  }
  // The curve turns the track by (spiral + body) / R and the outer (right) rail is higher.
  EXPECT_NEAR(A.heading(o.length_m), 18.0 / 50.0, 1e-9);
  const double s_body = 3.0 + 8.0 + 5.0;
  EXPECT_GT(A.toWorld({s_body, g.rail_center_y_m[1], g.rail_top_z_m}).z(),
            A.toWorld({s_body, g.rail_center_y_m[0], g.rail_top_z_m}).z() + 0.07);
}

TEST(RailWorld, RailsLeanOnCantedPlatesWithSpikeHoles) {
  RailWorldOptions o;
  o.length_m = 3.0;
  o.seed = 2;
  o.ballast_stones_per_m2 = 0;
  o.first_joint_x_m = 100;
  // Rails lean 1:40 towards the gauge. The section is symmetric about its web's axis, so that
  // axis is a principal axis of the section's vertices (taken at the rail's start, x = -0.5).
  for (double n : {40.0, 0.0}) {
    o.rail_cant_n = n;
    const World w = buildRailWorld(o);
    std::set<int> section;
    for (std::size_t t = 0; t < w.mesh.triangles.size(); ++t)
      if (w.mesh.materials[t] == kRailHead || w.mesh.materials[t] == kRailWeb)
        for (int k = 0; k < 3; ++k) {
          const int i = w.mesh.triangles[t][k];
          const Eigen::Vector3f& v = w.mesh.vertices[i];
          if (std::abs(v.x() + 0.5f) < 1e-4f && v.y() > 0) section.insert(i);  // left rail
        }
    ASSERT_GT(section.size(), 20u);
    Eigen::Vector2d mean = Eigen::Vector2d::Zero();
    for (int i : section) mean += w.mesh.vertices[i].tail<2>().cast<double>();
    mean /= double(section.size());
    Eigen::Matrix2d C = Eigen::Matrix2d::Zero();
    for (int i : section) {
      const Eigen::Vector2d d = w.mesh.vertices[i].tail<2>().cast<double>() - mean;
      C += d * d.transpose();
    }
    const Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> eig(C);
    Eigen::Vector2d axis = eig.eigenvectors().col(1);  // the section is taller than wide
    if (axis.y() < 0) axis = -axis;
    // Up the axis the head leans towards the gauge (-y for the left rail) by 1/n.
    EXPECT_NEAR(-axis.x() / axis.y(), n > 0 ? 1.0 / n : 0.0, 1e-4) << "1:" << n;
  }
  // Each plate has two spike holes a side; a missing spike leaves its hole open down to the tie.
  o.rail_cant_n = 40;
  const World plain = buildRailWorld(o);
  o.missing_spikes = {{2, 0, 0}};
  const World missing = buildRailWorld(o);
  const RayCaster plain_caster(plain.mesh), missing_caster(missing.mesh);
  const Eigen::Vector3d p = missing.defects.at(0).position;  // where the head's top was
  int open_plain = 0, open_missing = 0;
  for (double dy = -0.03; dy <= 0.03; dy += 0.001) {
    const Eigen::Vector3f from(float(p.x()), float(p.y() + dy), 1.0f), down(0, 0, -1);
    open_plain += 1.0f - plain_caster.castRay(from, down, 2.0f) < 0.001f;
    open_missing += 1.0f - missing_caster.castRay(from, down, 2.0f) < 0.001f;
  }
  EXPECT_LE(open_plain, 1);      // the head covers its hole but for the shank's 1 mm clearance
  EXPECT_GE(open_missing, 12);   // an 11/16 in hole, seen from above through to the tie top
  // The plate's empty gauge-side hole, the tie centre's other side, is open in both.
  const double x_empty = plain.rail.tie_x_m[2] + 0.045;
  int open_empty = 0;
  for (double dy = -0.03; dy <= 0.03; dy += 0.001)
    open_empty += 1.0f - plain_caster.castRay(Eigen::Vector3f(float(x_empty), float(p.y() + dy), 1.0f),
                                              Eigen::Vector3f(0, 0, -1), 2.0f) < 0.001f;
  EXPECT_GE(open_empty, 12);
}

TEST(RailWorld, TilesMakeUpTheWorld) {
  RailWorldOptions o;
  o.length_m = 7.0;
  o.seed = 12;
  o.first_joint_x_m = 3.1;
  o.grass_tufts_per_m2 = 20;
  o.raised_spikes = {{4, 0, 0, 15.0}};
  o.railhead_objects = {{5.05, 1, 40.0}};
  o.vegetation = {{2.3, 0.4, 120.0}};
  o.alignment.curves = {{1.0, 2.0, 2.0, 60.0, 40.0}};
  const World whole = buildRailWorld(o);
  // Cut on whole metres, through stones, a tie, the joint bar and the curve.
  std::vector<World> tiles;
  const double inf = std::numeric_limits<double>::infinity();
  const double cuts[] = {-inf, 2.0, 3.0, 5.0, inf};
  for (int k = 0; k < 4; ++k) tiles.push_back(buildRailWorldTile(o, cuts[k], cuts[k + 1]));
  std::vector<const TriangleMesh*> meshes;
  std::size_t triangles = 0;
  for (const auto& t : tiles) {
    meshes.push_back(&t.mesh);
    triangles += t.mesh.triangles.size();
    ASSERT_EQ(t.defects.size(), whole.defects.size());  // every tile knows all the truth
    for (std::size_t i = 0; i < t.defects.size(); ++i) EXPECT_EQ(t.defects[i].position, whole.defects[i].position);
  }
  // Only the rails' and bed's cuts add triangles (end caps and strip ends).
  EXPECT_GE(triangles, whole.mesh.triangles.size());
  EXPECT_LT(triangles, whole.mesh.triangles.size() + 1000);
  // Seen from above and at a slant, the tiles together are the world.
  const RayCaster one(whole.mesh), many(meshes);
  int differ = 0, hits = 0;
  for (double x = -0.3; x < 7.3; x += 0.011)
    for (double y = -2.0; y <= 2.0; y += 0.05)
      for (const Eigen::Vector3f& d : {Eigen::Vector3f(0, 0, -1), Eigen::Vector3f(0.5f, 0.3f, -0.8f).normalized()}) {
        const Eigen::Vector3f from = whole.rail.alignment.toWorld({x, y, 1.0}).cast<float>();
        const RayHit a = one.castRayHit(from, d, 3.0f), b = many.castRayHit(from, d, 3.0f);
        hits += a.range > 0;
        differ += std::abs(a.range - b.range) > 1e-5f || a.material != b.material;
      }
  EXPECT_GT(hits, 100000);
  EXPECT_EQ(differ, 0);
  EXPECT_THROW(buildRailWorldTile(o, 2.5, 4.0), std::invalid_argument);
}

TEST(RailWorld, RandomSpikesAreDistinctSeededAndAvoidExcluded) {
  const std::vector<SpikeRef> exclude = {{3, 0, 0}, {4, 1, 1}};
  const auto a = randomSpikes(30, 5, 20, exclude);
  const auto b = randomSpikes(30, 5, 20, exclude);
  ASSERT_EQ(a.size(), 30u);
  for (std::size_t i = 0; i < a.size(); ++i) {
    EXPECT_EQ(a[i].tie, b[i].tie);
    EXPECT_EQ(a[i].spike, b[i].spike);
    for (const auto& e : exclude)
      EXPECT_FALSE(a[i].tie == e.tie && a[i].rail == e.rail && a[i].spike == e.spike);
    for (std::size_t j = 0; j < i; ++j)
      EXPECT_FALSE(a[i].tie == a[j].tie && a[i].rail == a[j].rail && a[i].spike == a[j].spike);
  }
  EXPECT_EQ(randomSpikes(100, 5, 2).size(), 8u);  // only 2 ties x 2 rails x 2 spikes exist
}

TEST(RailWorld, MissingSpikeAndRailheadObjectTruth) {
  RailWorldOptions o;
  o.length_m = 4.0;
  o.seed = 8;
  o.ballast_stones_per_m2 = 0;
  const World plain = buildRailWorld(o);
  o.missing_spikes = {{2, 0, 1}};
  o.railhead_objects = {{2.5, 1, 40.0}};
  const World w = buildRailWorld(o);
  ASSERT_EQ(w.defects.size(), 2u);
  EXPECT_EQ(w.defects[0].type, "missing_spike");
  EXPECT_EQ(w.defects[1].type, "foreign_object");
  // The missing spike's shank and head (2 boxes of 12 triangles) are gone; the object is a
  // 20-face stone.
  EXPECT_EQ(w.mesh.triangles.size(), plain.mesh.triangles.size() - 24 + 20);
  EXPECT_NEAR(w.defects[0].position.x(), w.rail.tie_x_m[2] + 0.045, 1e-9);
  EXPECT_GT(w.defects[0].position.y(), w.rail.rail_center_y_m[0]);  // field side of the left rail
  EXPECT_NEAR(w.defects[1].position.x(), 2.5, 0.03);
  EXPECT_NEAR(w.defects[1].position.y(), w.rail.rail_center_y_m[1], 0.03);
  EXPECT_GT(w.defects[1].height_mm, 5.0);   // its top stands above the railhead ...
  EXPECT_LT(w.defects[1].height_mm, 40.0);  // ... by less than its size
}

TEST(RailWorld, GaugeWideningMovesTheRailOutwards) {
  RailWorldOptions o;
  o.length_m = 6.0;
  o.ballast_stones_per_m2 = 0;
  o.first_joint_x_m = 100;
  o.gauge_widening = {{2.0, 1.5, 12.0, 1}};
  const World w = buildRailWorld(o);
  ASSERT_EQ(w.defects.size(), 1u);
  EXPECT_EQ(w.defects[0].type, "gauge_widening");
  // The right rail's inner (gauge) face at x = 2.75 m is 12 mm further out than at x = 1 m.
  // Largest y of the right railhead's triangles that span x.
  auto inner_face = [&](double x) {
    float y_max = -1e9f;
    for (std::size_t t = 0; t < w.mesh.triangles.size(); ++t) {
      if (w.mesh.materials[t] != kRailHead) continue;
      float x0 = 1e9f, x1 = -1e9f, y = -1e9f;
      for (int k = 0; k < 3; ++k) {
        const auto& v = w.mesh.vertices[w.mesh.triangles[t][k]];
        x0 = std::min(x0, v.x()), x1 = std::max(x1, v.x()), y = std::max(y, v.y());
      }
      if (y < 0 && x0 < x && x < x1) y_max = std::max(y_max, y);
    }
    return y_max;
  };
  EXPECT_NEAR(inner_face(0.75) - inner_face(2.75), 0.012, 1e-5);
  EXPECT_NEAR(w.defects[0].position.y(), w.rail.rail_center_y_m[1] - 0.012, 1e-9);
  o.gauge_widening = {{5.0, 1.5, 12.0, 1}};  // past the end of the track
  EXPECT_THROW(buildRailWorld(o), std::invalid_argument);
}

TEST(RailWorld, VegetationTruthIsTheTuftTop) {
  RailWorldOptions o;
  o.length_m = 3.0;
  o.ballast_stones_per_m2 = 0;
  o.vegetation = {{1.7, -1.0, 150.0}};
  const World w = buildRailWorld(o);
  ASSERT_EQ(w.defects.size(), 1u);
  const TrueDefect& d = w.defects[0];
  EXPECT_EQ(d.type, "vegetation");
  EXPECT_NEAR(d.position.x(), 1.7, 0.07);
  EXPECT_NEAR(d.position.y(), -1.0, 0.07);
  EXPECT_GT(d.height_mm, 75.0);   // blades are 0.5-1.0 of the height ...
  EXPECT_LE(d.height_mm, 150.0);  // ... and never taller
  o.vegetation = {{1.7, -3.0, 150.0}};
  EXPECT_THROW(buildRailWorld(o), std::invalid_argument);
}

TEST(RailWorld, JointBarsSitInTheFishingSpace) {
  RailWorldOptions o;
  o.length_m = 6.0;
  o.ballast_stones_per_m2 = 0;
  o.first_joint_x_m = 3.0;
  o.joint_bars = false;
  const World bare = buildRailWorld(o);
  o.joint_bars = true;
  const World barred = buildRailWorld(o);
  // 2 rails x 2 bars (12 triangles) and 8 hex bolt ends (6 sides x 2 + 2 caps x 4 = 20).
  EXPECT_EQ(barred.mesh.triangles.size() - bare.mesh.triangles.size(), 4u * (12 + 4 * 20));
  const RailProfile p = makeRailProfile("115RE");
  float zmin = 1e9f, zmax = -1e9f;
  for (std::size_t t = 0; t < barred.mesh.triangles.size(); ++t) {
    if (barred.mesh.materials[t] != kJointBar) continue;
    for (int k = 0; k < 3; ++k) {
      zmin = std::min(zmin, barred.mesh.vertices[barred.mesh.triangles[t][k]].z());
      zmax = std::max(zmax, barred.mesh.vertices[barred.mesh.triangles[t][k]].z());
    }
  }
  EXPECT_GT(zmin, 0.75 * 0.0254 + p.fishing_bottom_m - 1e-6);
  EXPECT_LT(zmax, 0.75 * 0.0254 + p.fishing_top_m + 1e-6);

  // A missing bolt takes its head and its nut (20 triangles each) and is in the truth.
  o.missing_bolts = {{0, 1, 2}};
  const World missing = buildRailWorld(o);
  EXPECT_EQ(barred.mesh.triangles.size() - missing.mesh.triangles.size(), 40u);
  ASSERT_EQ(missing.defects.size(), 1u);
  EXPECT_EQ(missing.defects[0].type, "missing_bolt");
  EXPECT_NEAR(missing.defects[0].position.x(), 3.0 + 2.5 * 0.0254, 1e-9);
  EXPECT_LT(missing.defects[0].position.y(), missing.rail.rail_center_y_m[1]);  // right rail, field side
  o.missing_bolts = {{1, 0, 0}};  // there is one joint only
  EXPECT_THROW(buildRailWorld(o), std::invalid_argument);
}

}  // namespace
}  // namespace scanbench
