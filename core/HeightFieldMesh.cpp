#include "core/HeightFieldMesh.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <limits>
#include <map>
#include <utility>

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

namespace {

using CellKey = std::pair<long, long>;
struct Top {
  float z;
  std::array<std::uint8_t, 3> rgb;
};

/// The top of each cell (its points' top quantile by z) of the points of `map` in x [x0_m, x1_m)
/// whose cell column lies in [i0, i1), into `tops`.
void cellTops(const std::vector<MapPoint>& map, const HeightFieldOptions& o, long i0, long i1,
              std::map<CellKey, Top>* tops) {
  const double inv = 1.0 / o.cell_m;
  std::map<CellKey, std::vector<std::size_t>> cells;
  for (std::size_t k = 0; k < map.size(); ++k) {
    const auto& p = map[k].position;
    if (p.x() < o.x0_m || p.x() >= o.x1_m) continue;
    const long i = long(std::floor(p.x() * inv)), j = long(std::floor(p.y() * inv));
    if (i >= i0 && i < i1) cells[{i, j}].push_back(k);
  }
  for (auto& [key, pts] : cells) {
    std::sort(pts.begin(), pts.end(), [&](std::size_t a, std::size_t b) { return map[a].position.z() < map[b].position.z(); });
    const std::size_t q = std::min(pts.size() - 1, std::size_t(std::lround(o.top_quantile * double(pts.size() - 1))));
    const MapPoint& top = map[pts[q]];
    (*tops)[key] = {top.position.z(), top.rgb};
  }
}

/// A vertex per cell, row by row (a fixed order), and two triangles per 2 x 2 block of them.
TriangleMesh assemble(const std::map<CellKey, Top>& tops, const HeightFieldOptions& o) {
  if (tops.empty()) throw InputError("height field: no map point in x [" + std::to_string(o.x0_m) + ", " +
                                     std::to_string(o.x1_m) + ")");
  long i_lo = std::numeric_limits<long>::max(), i_hi = std::numeric_limits<long>::min(), j_lo = i_lo, j_hi = i_hi;
  for (const auto& [key, t] : tops)
    i_lo = std::min(i_lo, key.first), i_hi = std::max(i_hi, key.first), j_lo = std::min(j_lo, key.second),
    j_hi = std::max(j_hi, key.second);
  TriangleMesh mesh;
  const long ni = i_hi - i_lo + 1, nj = j_hi - j_lo + 1;
  std::vector<int> vertex(std::size_t(ni * nj), -1);
  std::vector<std::uint16_t> color(std::size_t(ni * nj), 0);
  for (const auto& [key, top] : tops) {
    const auto [i, j] = key;
    const std::size_t idx = std::size_t((i - i_lo) * nj + (j - j_lo));
    vertex[idx] = int(mesh.addVertex({(i + 0.5) * o.cell_m, (j + 0.5) * o.cell_m, top.z}));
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

}  // namespace

TriangleMesh heightFieldMesh(const std::vector<MapPoint>& map, const HeightFieldOptions& o) {
  std::string error;
  if (!o.IsValid(&error)) throw std::invalid_argument("height field: " + error);
  std::map<CellKey, Top> tops;
  cellTops(map, o, std::numeric_limits<long>::min(), std::numeric_limits<long>::max(), &tops);
  return assemble(tops, o);
}

TriangleMesh heightFieldMesh(const PriorMap& map, const HeightFieldOptions& o, double strip_m) {
  std::string error;
  if (!o.IsValid(&error)) throw std::invalid_argument("height field: " + error);
  if (!(strip_m > 0)) throw std::invalid_argument("height field: strip_m must be > 0");
  std::map<CellKey, Top> tops;
  if (map.size() > 0) {
    // Strips of whole cell columns, each read from the map with a cell to spare either side.
    const Eigen::AlignedBox2d& b = map.bounds();
    const double x0 = std::max(o.x0_m, b.min().x()), x1 = std::min(o.x1_m, b.max().x());
    const long per = std::max(1L, long(std::floor(strip_m / o.cell_m)));
    for (long i = long(std::floor(x0 / o.cell_m)); double(i) * o.cell_m <= x1; i += per) {
      const Eigen::AlignedBox2d box(Eigen::Vector2d(double(i - 1) * o.cell_m, b.min().y()),
                                    Eigen::Vector2d(double(i + per + 1) * o.cell_m, b.max().y()));
      cellTops(map.region(box), o, i, i + per, &tops);
    }
  }
  return assemble(tops, o);
}

}  // namespace scanbench
