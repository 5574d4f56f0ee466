#pragma once
/// Triangle meshes as binary PLY with per-vertex color (MeshLab, CloudCompare, Open3D).
#include <array>
#include <cstdint>
#include <cstdio>
#include <string>
#include <vector>

#include "core/TriangleMesh.hpp"

namespace scanbench {

/// Writes `mesh` atomically; vertex colors come from `material_rgb[material]` of a triangle
/// that uses the vertex.
void writeMeshPly(const std::string& path, const TriangleMesh& mesh,
                  const std::vector<std::array<std::uint8_t, 3>>& material_rgb);

/// The same file written piece by piece (the tiles of a long world): vertices and faces go to
/// two staging files, joined under the header by `commit`. Nothing appears at `path` before.
class MeshPlyStream {
 public:
  MeshPlyStream(const std::string& path, std::vector<std::array<std::uint8_t, 3>> material_rgb);
  ~MeshPlyStream();
  MeshPlyStream(const MeshPlyStream&) = delete;
  MeshPlyStream& operator=(const MeshPlyStream&) = delete;
  void append(const TriangleMesh& mesh);
  void commit();
  std::size_t vertices() const { return vertices_; }
  std::size_t triangles() const { return triangles_; }

 private:
  std::string path_;
  std::vector<std::array<std::uint8_t, 3>> material_rgb_;
  std::string vertex_path_, face_path_;
  std::FILE* vertex_file_ = nullptr;
  std::FILE* face_file_ = nullptr;
  std::size_t vertices_ = 0, triangles_ = 0;
};

}  // namespace scanbench
