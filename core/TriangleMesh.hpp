#pragma once
/// Indexed triangle mesh with one material id per triangle, and one object id per triangle
/// (0: background; a world's defect d has id d + 1, so its pixels can be labelled).
#include <Eigen/Geometry>
#include <cstdint>
#include <vector>

namespace scanbench {

struct TriangleMesh {
  std::vector<Eigen::Vector3f> vertices;
  std::vector<Eigen::Vector3i> triangles;
  std::vector<std::uint16_t> materials;  ///< (triangles.size())
  std::vector<std::uint16_t> objects;    ///< (triangles.size())

  std::size_t addVertex(const Eigen::Vector3d& p) {
    vertices.push_back(p.cast<float>());
    return vertices.size() - 1;
  }
  void addTriangle(std::size_t a, std::size_t b, std::size_t c, std::uint16_t material) {
    triangles.emplace_back(int(a), int(b), int(c));
    materials.push_back(material);
    objects.push_back(0);
  }
  /// Marks the triangles from `first` on as object `id`.
  void markObject(std::size_t first, std::uint16_t id) {
    for (std::size_t t = first; t < objects.size(); ++t) objects[t] = id;
  }
  void addQuad(std::size_t a, std::size_t b, std::size_t c, std::size_t d, std::uint16_t material) {
    addTriangle(a, b, c, material);
    addTriangle(a, c, d, material);
  }
  /// Appends `other`, its vertices placed by `T`.
  void append(const TriangleMesh& other,
              const Eigen::Isometry3d& T = Eigen::Isometry3d::Identity()) {
    const int base = int(vertices.size());
    for (const auto& v : other.vertices) vertices.push_back((T * v.cast<double>()).cast<float>());
    for (const auto& t : other.triangles) triangles.push_back(t + Eigen::Vector3i::Constant(base));
    materials.insert(materials.end(), other.materials.begin(), other.materials.end());
    objects.insert(objects.end(), other.objects.begin(), other.objects.end());
  }
};

}  // namespace scanbench
