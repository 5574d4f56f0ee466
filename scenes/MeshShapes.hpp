#pragma once
/// Primitive solids appended to a TriangleMesh.
#include <Eigen/Geometry>
#include <random>
#include <optional>
#include <vector>

#include "core/TriangleMesh.hpp"

namespace scanbench {

/// Axis-aligned box of half extents `half` placed by `T` (box centre at the origin of T).
void addBox(TriangleMesh& mesh, const Eigen::Isometry3d& T, const Eigen::Vector3d& half,
            std::uint16_t material);

/// Triangles (vertex index triples) of a simple counter-clockwise polygon, by ear clipping.
std::vector<Eigen::Vector3i> triangulatePolygon(const std::vector<Eigen::Vector2d>& polygon);

/// A closed counter-clockwise (y, z) polygon extruded along x from x0 to x1, offset by
/// (y0, z0) at x0 and (y0, z1) at x1 (z1 = z0 unless given: a sloped piece), with end caps of
/// `cap_material`; the side wall of edge i gets `edge_material[i]`.
void addExtrusion(TriangleMesh& mesh, const std::vector<Eigen::Vector2d>& polygon, double x0,
                  double x1, double y0, double z0, const std::vector<std::uint16_t>& edge_material,
                  std::uint16_t cap_material, std::optional<double> z1 = std::nullopt);

/// A ballast stone: an icosahedron with radially jittered vertices and an ellipsoidal scale,
/// `size_m` across, placed by `T`.
void addStone(TriangleMesh& mesh, const Eigen::Isometry3d& T, double size_m, std::mt19937_64& rng,
              std::uint16_t material);

}  // namespace scanbench
