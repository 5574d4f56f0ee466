#include "core/HeightFieldMesh.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <unordered_map>

#include "core/Error.hpp"

namespace scanbench {

bool HeightFieldOptions::IsValid(std::string* error) const {
  std::string e;
  if (!(cell_m > 0)) e = "cell_m must be > 0";
  else if (!(x1_m > x0_m)) e = "x1_m must exceed x0_m";
  else if (!(top_quantile >= 0 && top_quantile <= 1)) e = "top_quantile must be in [0, 1]";
  if (!e.empty() && error) *error = e;
  return e.empty();
}

std::vector<std::array<std::uint8_t, 3>> heightFieldPalette() {
  std::vector<std::array<std::uint8_t, 3>> p(32768);
  for (int m = 0; m < 32768; ++m)
    p[m] = {std::uint8_t(((m >> 10) & 31) * 255 / 31), std::uint8_t(((m >> 5) & 31) * 255 / 31),
            std::uint8_t((m & 31) * 255 / 31)};
  return p;
}

TriangleMesh heightFieldMesh(const std::vector<MapPoint>& map, const HeightFieldOptions& o) {
  std::string error;
  if (!o.IsValid(&error)) throw std::invalid_argument("height field: " + error);
  const double inv = 1.0 / o.cell_m;
  struct Cell {
    std::vector<std::size_t> points;
  };
  auto key = [](long i, long j) { return (std::uint64_t(std::uint32_t(i)) << 32) | std::uint32_t(j); };
  std::unordered_map<std::uint64_t, Cell> cells;
  long i_lo = std::numeric_limits<long>::max(), i_hi = std::numeric_limits<long>::min(), j_lo = i_lo, j_hi = i_hi;
  for (std::size_t k = 0; k < map.size(); ++k) {
    const auto& p = map[k].position;
    if (p.x() < o.x0_m || p.x() >= o.x1_m) continue;
    const long i = long(std::floor(p.x() * inv)), j = long(std::floor(p.y() * inv));
    cells[key(i, j)].points.push_back(k);
    i_lo = std::min(i_lo, i), i_hi = std::max(i_hi, i), j_lo = std::min(j_lo, j), j_hi = std::max(j_hi, j);
  }
  if (cells.empty()) throw InputError("height field: no map point in x [" + std::to_string(o.x0_m) + ", " +
                                      std::to_string(o.x1_m) + ")");
  TriangleMesh mesh;
  const long ni = i_hi - i_lo + 1, nj = j_hi - j_lo + 1;
  std::vector<int> vertex(std::size_t(ni * nj), -1);
  std::vector<std::uint16_t> color(std::size_t(ni * nj), 0);
  // Row by row, so vertices come in a fixed order (the hash map's order is not).
  for (long i = i_lo; i <= i_hi; ++i)
    for (long j = j_lo; j <= j_hi; ++j) {
      const auto it = cells.find(key(i, j));
      if (it == cells.end()) continue;
      std::vector<std::size_t> pts = it->second.points;
      std::sort(pts.begin(), pts.end(), [&](std::size_t a, std::size_t b) { return map[a].position.z() < map[b].position.z(); });
      const std::size_t q = std::min(pts.size() - 1, std::size_t(std::lround(o.top_quantile * double(pts.size() - 1))));
      const MapPoint& top = map[pts[q]];
      const std::size_t idx = std::size_t((i - i_lo) * nj + (j - j_lo));
      vertex[idx] = int(mesh.addVertex({(i + 0.5) * o.cell_m, (j + 0.5) * o.cell_m, top.position.z()}));
      color[idx] = std::uint16_t(((top.rgb[0] >> 3) << 10) | ((top.rgb[1] >> 3) << 5) | (top.rgb[2] >> 3));
    }
  for (long a = 0; a + 1 < ni; ++a)
    for (long b = 0; b + 1 < nj; ++b) {
      const int v00 = vertex[a * nj + b], v10 = vertex[(a + 1) * nj + b], v01 = vertex[a * nj + b + 1],
                v11 = vertex[(a + 1) * nj + b + 1];
      const std::uint16_t c = color[a * nj + b];
      // Counter-clockwise seen from above (normals up).
      if (v00 >= 0 && v10 >= 0 && v11 >= 0) mesh.addTriangle(v00, v10, v11, c);
      if (v00 >= 0 && v11 >= 0 && v01 >= 0) mesh.addTriangle(v00, v11, v01, c);
    }
  return mesh;
}

}  // namespace scanbench
