#include "core/MeshIo.hpp"

#include "core/AtomicFile.hpp"

namespace scanbench {

void writeMeshPly(const std::string& path, const TriangleMesh& mesh,
                  const std::vector<std::array<std::uint8_t, 3>>& material_rgb) {
  std::vector<std::array<std::uint8_t, 3>> color(mesh.vertices.size(), {{128, 128, 128}});
  for (std::size_t t = 0; t < mesh.triangles.size(); ++t)
    for (int k = 0; k < 3; ++k) color[mesh.triangles[t][k]] = material_rgb.at(mesh.materials[t]);
  AtomicOfstream file(path, true);
  auto& out = file.stream();
  out << "ply\nformat binary_little_endian 1.0\ncomment scanbench world\n"
      << "element vertex " << mesh.vertices.size() << "\n"
      << "property float x\nproperty float y\nproperty float z\n"
      << "property uchar red\nproperty uchar green\nproperty uchar blue\n"
      << "element face " << mesh.triangles.size() << "\n"
      << "property list uchar int vertex_indices\nend_header\n";
  for (std::size_t i = 0; i < mesh.vertices.size(); ++i) {
    out.write(reinterpret_cast<const char*>(mesh.vertices[i].data()), 3 * sizeof(float));
    out.write(reinterpret_cast<const char*>(color[i].data()), 3);
  }
  for (const auto& t : mesh.triangles) {
    const std::uint8_t n = 3;
    out.write(reinterpret_cast<const char*>(&n), 1);
    out.write(reinterpret_cast<const char*>(t.data()), 3 * sizeof(int));
  }
  file.commit();
}

}  // namespace scanbench
