#pragma once
/// Triangle meshes as binary PLY with per-vertex color (MeshLab, CloudCompare, Open3D).
#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "core/TriangleMesh.hpp"

namespace scanbench {

/// Writes `mesh` atomically; vertex colors come from `material_rgb[material]` of a triangle
/// that uses the vertex.
void writeMeshPly(const std::string& path, const TriangleMesh& mesh,
                  const std::vector<std::array<std::uint8_t, 3>>& material_rgb);

}  // namespace scanbench
