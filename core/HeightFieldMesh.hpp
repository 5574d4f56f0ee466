#pragma once
/// Height-field meshes of a map (thesis, sec. 5.x: 50 cm over 100 m, 1 cm over 10 m, 1 mm over
/// 1 m): the map's top surface on a grid over its x-y plane, one vertex per cell that has
/// points, two triangles per 2 x 2 block of such cells.
#include <array>
#include <cstdint>
#include <limits>
#include <string>
#include <vector>

#include "core/PointMap.hpp"
#include "core/PriorMap.hpp"
#include "core/TriangleMesh.hpp"

namespace scanbench {

struct HeightFieldOptions {
  double cell_m = 0.01;
  double x0_m = -std::numeric_limits<double>::infinity();  ///< map-frame x range
  double x1_m = std::numeric_limits<double>::infinity();
  double top_quantile = 0.9;   ///< a cell's height: this quantile of its points' z (the top, robustly)
  bool IsValid(std::string* error) const;
};

/// The mesh (materials index `heightFieldPalette()`: the cell's color at 5 bits a channel).
/// Throws InputError if no map point lies in the range.
TriangleMesh heightFieldMesh(const std::vector<MapPoint>& map, const HeightFieldOptions& options);
/// The same mesh of a map read by region, `strip_m` of it along x at a time (each cell's vertex
/// comes from its own points alone).
TriangleMesh heightFieldMesh(const PriorMap& map, const HeightFieldOptions& options, double strip_m = 10.0);

/// 32768 colors: material m is (r, g, b) = 5-bit fields of m, scaled to 0..255.
std::vector<std::array<std::uint8_t, 3>> heightFieldPalette();

}  // namespace scanbench
