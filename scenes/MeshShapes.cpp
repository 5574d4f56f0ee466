#include "scenes/MeshShapes.hpp"

#include <cmath>

namespace scanbench {

void addBox(TriangleMesh& mesh, const Eigen::Isometry3d& T, const Eigen::Vector3d& half,
            std::uint16_t material) {
  std::size_t v[8];
  for (int i = 0; i < 8; ++i) {
    const Eigen::Vector3d c((i & 1) ? half.x() : -half.x(), (i & 2) ? half.y() : -half.y(),
                            (i & 4) ? half.z() : -half.z());
    v[i] = mesh.addVertex(T * c);
  }
  // Faces wound counter-clockwise seen from outside.
  mesh.addQuad(v[0], v[2], v[3], v[1], material);  // -z
  mesh.addQuad(v[4], v[5], v[7], v[6], material);  // +z
  mesh.addQuad(v[0], v[1], v[5], v[4], material);  // -y
  mesh.addQuad(v[2], v[6], v[7], v[3], material);  // +y
  mesh.addQuad(v[0], v[4], v[6], v[2], material);  // -x
  mesh.addQuad(v[1], v[3], v[7], v[5], material);  // +x
}

std::vector<Eigen::Vector3i> triangulatePolygon(const std::vector<Eigen::Vector2d>& polygon) {
  std::vector<int> left(polygon.size());
  for (std::size_t i = 0; i < polygon.size(); ++i) left[i] = int(i);
  auto cross = [&](int a, int b, int c) {
    const Eigen::Vector2d u = polygon[b] - polygon[a], v = polygon[c] - polygon[a];
    return u.x() * v.y() - u.y() * v.x();
  };
  std::vector<Eigen::Vector3i> triangles;
  while (left.size() > 3) {
    const int n = int(left.size());
    bool clipped = false;
    for (int k = 0; k < n && !clipped; ++k) {
      const int a = left[(k + n - 1) % n], b = left[k], c = left[(k + 1) % n];
      if (cross(a, b, c) <= 1e-15) continue;  // reflex or degenerate corner
      bool empty = true;
      for (int m : left) {
        if (m == a || m == b || m == c) continue;
        if (cross(a, b, m) >= 0 && cross(b, c, m) >= 0 && cross(c, a, m) >= 0) {
          empty = false;
          break;
        }
      }
      if (!empty) continue;
      triangles.emplace_back(a, b, c);
      left.erase(left.begin() + k);
      clipped = true;
    }
    if (!clipped) break;  // not a simple polygon: leave the rest open
  }
  if (left.size() == 3) triangles.emplace_back(left[0], left[1], left[2]);
  return triangles;
}

void addExtrusion(TriangleMesh& mesh, const std::vector<Eigen::Vector2d>& polygon, double x0,
                  double x1, double y0, double z0, const std::vector<std::uint16_t>& edge_material,
                  std::uint16_t cap_material, std::optional<double> z1) {
  const std::size_t n = polygon.size();
  const double z_end = z1.value_or(z0);
  std::vector<std::size_t> a(n), b(n);
  for (std::size_t i = 0; i < n; ++i) {
    a[i] = mesh.addVertex({x0, y0 + polygon[i].x(), z0 + polygon[i].y()});
    b[i] = mesh.addVertex({x1, y0 + polygon[i].x(), z_end + polygon[i].y()});
  }
  for (std::size_t i = 0; i < n; ++i) {
    const std::size_t j = (i + 1) % n;
    mesh.addQuad(a[i], b[i], b[j], a[j], edge_material[i]);
  }
  for (const auto& t : triangulatePolygon(polygon)) {
    mesh.addTriangle(a[t[0]], a[t[2]], a[t[1]], cap_material);
    mesh.addTriangle(b[t[0]], b[t[1]], b[t[2]], cap_material);
  }
}

void addStone(TriangleMesh& mesh, const Eigen::Isometry3d& T, double size_m, std::mt19937_64& rng,
              std::uint16_t material) {
  static const double phi = (1.0 + std::sqrt(5.0)) / 2.0;
  static const double base[12][3] = {{-1, phi, 0}, {1, phi, 0},   {-1, -phi, 0}, {1, -phi, 0},
                                     {0, -1, phi}, {0, 1, phi},   {0, -1, -phi}, {0, 1, -phi},
                                     {phi, 0, -1}, {phi, 0, 1},   {-phi, 0, -1}, {-phi, 0, 1}};
  static const int faces[20][3] = {{0, 11, 5}, {0, 5, 1},  {0, 1, 7},   {0, 7, 10}, {0, 10, 11},
                                   {1, 5, 9},  {5, 11, 4}, {11, 10, 2}, {10, 7, 6}, {7, 1, 8},
                                   {3, 9, 4},  {3, 4, 2},  {3, 2, 6},   {3, 6, 8},  {3, 8, 9},
                                   {4, 9, 5},  {2, 4, 11}, {6, 2, 10},  {8, 6, 7},  {9, 8, 1}};
  std::uniform_real_distribution<double> jitter(0.75, 1.15), axis(0.6, 1.0);
  const Eigen::Vector3d scale(1.0, axis(rng), axis(rng) * 0.8);
  const double r = size_m / 2.0 / std::sqrt(1.0 + phi * phi);
  std::size_t v[12];
  for (int i = 0; i < 12; ++i) {
    const Eigen::Vector3d p(base[i][0], base[i][1], base[i][2]);
    v[i] = mesh.addVertex(T * (p.cwiseProduct(scale) * r * jitter(rng)));
  }
  for (const auto& f : faces) mesh.addTriangle(v[f[0]], v[f[1]], v[f[2]], material);
}

}  // namespace scanbench
