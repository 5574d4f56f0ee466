#include "core/MeshIo.hpp"

#include <fstream>
#include <stdexcept>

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

MeshPlyStream::MeshPlyStream(const std::string& path, std::vector<std::array<std::uint8_t, 3>> material_rgb)
    : path_(path), material_rgb_(std::move(material_rgb)),
      vertex_path_(path + ".vertices.partial"), face_path_(path + ".faces.partial") {
  vertex_file_ = std::fopen(vertex_path_.c_str(), "wb");
  face_file_ = std::fopen(face_path_.c_str(), "wb");
  if (!vertex_file_ || !face_file_) throw std::runtime_error(path + ": cannot write");
}

MeshPlyStream::~MeshPlyStream() {
  if (vertex_file_) std::fclose(vertex_file_);
  if (face_file_) std::fclose(face_file_);
  std::remove(vertex_path_.c_str());
  std::remove(face_path_.c_str());
}

void MeshPlyStream::append(const TriangleMesh& mesh) {
  std::vector<std::array<std::uint8_t, 3>> color(mesh.vertices.size(), {{128, 128, 128}});
  for (std::size_t t = 0; t < mesh.triangles.size(); ++t)
    for (int k = 0; k < 3; ++k) color[mesh.triangles[t][k]] = material_rgb_.at(mesh.materials[t]);
  std::vector<char> buffer;
  buffer.reserve(mesh.vertices.size() * 15);
  for (std::size_t i = 0; i < mesh.vertices.size(); ++i) {
    const char* p = reinterpret_cast<const char*>(mesh.vertices[i].data());
    buffer.insert(buffer.end(), p, p + 3 * sizeof(float));
    buffer.insert(buffer.end(), color[i].begin(), color[i].end());
  }
  bool ok = std::fwrite(buffer.data(), 1, buffer.size(), vertex_file_) == buffer.size();
  buffer.clear();
  for (const auto& t : mesh.triangles) {
    buffer.push_back(3);
    for (int k = 0; k < 3; ++k) {
      const int index = static_cast<int>(vertices_) + t[k];
      const char* p = reinterpret_cast<const char*>(&index);
      buffer.insert(buffer.end(), p, p + sizeof(int));
    }
  }
  ok &= std::fwrite(buffer.data(), 1, buffer.size(), face_file_) == buffer.size();
  if (!ok) throw std::runtime_error(path_ + ": write failed (disk full?)");
  vertices_ += mesh.vertices.size();
  triangles_ += mesh.triangles.size();
}

void MeshPlyStream::commit() {
  std::fclose(vertex_file_);
  std::fclose(face_file_);
  vertex_file_ = face_file_ = nullptr;
  AtomicOfstream file(path_, true);
  auto& out = file.stream();
  out << "ply\nformat binary_little_endian 1.0\ncomment scanbench world\n"
      << "element vertex " << vertices_ << "\n"
      << "property float x\nproperty float y\nproperty float z\n"
      << "property uchar red\nproperty uchar green\nproperty uchar blue\n"
      << "element face " << triangles_ << "\n"
      << "property list uchar int vertex_indices\nend_header\n";
  for (const std::string& part : {vertex_path_, face_path_}) {
    std::ifstream in(part, std::ios::binary);
    out << in.rdbuf();
  }
  file.commit();
}

}  // namespace scanbench
