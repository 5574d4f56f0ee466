// Height-field meshes of a map: a plane with a box on it, meshed at two cell sizes.
#include <gtest/gtest.h>

#include "core/Error.hpp"
#include "core/HeightFieldMesh.hpp"

namespace scanbench {
namespace {

std::vector<MapPoint> planeWithBox() {
  std::vector<MapPoint> map;
  for (double x = 0.0025; x < 2; x += 0.005)
    for (double y = 0.0025; y < 1; y += 0.005) {
      MapPoint p;
      const bool box = x > 1.0 && x < 1.2 && y > 0.4 && y < 0.6;
      p.position = Eigen::Vector3d(x, y, 0.01 * x + (box ? 0.05 : 0.0)).cast<float>();
      p.rgb = {200, 100, 50};
      map.push_back(p);
    }
  return map;
}

TEST(HeightFieldMesh, SamplesTheTopSurfaceOnTheGrid) {
  const std::vector<MapPoint> map = planeWithBox();
  HeightFieldOptions o;
  o.cell_m = 0.02;
  const TriangleMesh mesh = heightFieldMesh(map, o);
  EXPECT_EQ(mesh.vertices.size(), 100u * 50u);
  EXPECT_EQ(mesh.triangles.size(), 2u * 99u * 49u);
  for (const auto& v : mesh.vertices) {
    const bool box = v.x() > 1.0 && v.x() < 1.2 && v.y() > 0.4 && v.y() < 0.6;
    EXPECT_NEAR(v.z(), 0.01 * v.x() + (box ? 0.05 : 0.0), 2e-4) << v.transpose();
  }
  for (const auto& t : mesh.triangles) {  // counter-clockwise from above
    const Eigen::Vector3f n = (mesh.vertices[t[1]] - mesh.vertices[t[0]]).cross(mesh.vertices[t[2]] - mesh.vertices[t[0]]);
    EXPECT_GT(n.z(), 0.f);
  }
  const auto palette = heightFieldPalette();
  EXPECT_EQ(palette[mesh.materials[0]][0], 25 * 255 / 31);  // 200 to 5 bits (25) and back
  // A window of x only.
  o.x0_m = 0.5, o.x1_m = 1.0;
  EXPECT_EQ(heightFieldMesh(map, o).vertices.size(), 25u * 50u);
  o.x0_m = 5.0, o.x1_m = 6.0;
  EXPECT_THROW(heightFieldMesh(map, o), InputError);
  o.cell_m = 0;
  EXPECT_THROW(heightFieldMesh(map, o), std::invalid_argument);
}

// A map read by region, a strip at a time (strips a cell wide, and a few cells), meshes to the
// mesh of the map whole, vertex for vertex.
TEST(HeightFieldMesh, MeshedAStripAtATimeIsTheWholeMapsMesh) {
  const std::vector<MapPoint> map = planeWithBox();
  const PriorMap held(map);
  for (double cell : {0.02, 0.005}) {
    HeightFieldOptions o;
    o.cell_m = cell, o.x0_m = 0.3, o.x1_m = 1.7;
    const TriangleMesh whole = heightFieldMesh(map, o);
    for (double strip : {cell, 0.13}) {
      const TriangleMesh parts = heightFieldMesh(held, o, strip);
      ASSERT_EQ(parts.vertices.size(), whole.vertices.size()) << cell << " " << strip;
      for (std::size_t i = 0; i < whole.vertices.size(); ++i) ASSERT_EQ(parts.vertices[i], whole.vertices[i]) << i;
      ASSERT_EQ(parts.triangles, whole.triangles);
      EXPECT_EQ(parts.materials, whole.materials);
    }
  }
}

}  // namespace
}  // namespace scanbench
