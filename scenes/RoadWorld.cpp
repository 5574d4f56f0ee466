#include "scenes/RoadWorld.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>
#include <stdexcept>

#include "core/Roughness.hpp"
#include "scenes/MeshShapes.hpp"

#include <tbb/parallel_for.h>

namespace scanbench {

namespace {

constexpr double kFrequencyStep = 0.01;  // cycles/m: the series repeats every 100 m
enum RoadMaterial : std::uint16_t { kSurface = 0, kMarking, kPothole, kCrack, kPatch, kGravel };

double smoothstep(double a, double b, double x) {
  const double t = std::clamp((x - a) / (b - a), 0.0, 1.0);
  return t * t * (3 - 2 * t);
}

/// Depth of the pothole's bowl at distance r from its centre: flat bottom, smooth rim.
double potholeDepth(const PotholeSpec& p, double x, double y) {
  const double R = p.diameter_m / 2, r = std::hypot(x - p.x_m, y - p.y_m);
  return r >= R ? 0.0 : p.depth_mm * 1e-3 * (1.0 - smoothstep(0.6 * R, R, r));
}

/// Cheap deterministic lattice noise in [-1, 1] (bilinear), for the macrotexture.
double latticeNoise(double x, double y, double cell, std::uint64_t seed) {
  const double u = x / cell, v = y / cell;
  const double fu = std::floor(u), fv = std::floor(v);
  auto h = [&](std::int64_t i, std::int64_t j) {
    std::uint64_t k = seed ^ (std::uint64_t(i) * 0x9E3779B97F4A7C15ULL) ^ (std::uint64_t(j) * 0xC2B2AE3D27D4EB4FULL);
    k ^= k >> 31;
    k *= 0xBF58476D1CE4E5B9ULL;
    k ^= k >> 29;
    return double(k >> 11) / 9007199254740992.0 * 2.0 - 1.0;
  };
  const auto i = std::int64_t(fu), j = std::int64_t(fv);
  const double a = u - fu, b = v - fv;
  return (1 - a) * (1 - b) * h(i, j) + a * (1 - b) * h(i + 1, j) + (1 - a) * b * h(i, j + 1) +
         a * b * h(i + 1, j + 1);
}

}  // namespace

bool RoadWorldOptions::IsValid(std::string* error) const {
  auto fail = [&](const std::string& e) {
    if (error) *error = e;
    return false;
  };
  if (!(length_m >= 1 && length_m <= 2000)) return fail("length_m must be in [1, 2000]");
  if (!(width_m >= 1 && width_m <= 10)) return fail("width_m must be in [1, 10]");
  if (iso_class.size() != 1 || iso_class[0] < 'A' || iso_class[0] > 'H')
    return fail("iso_class must be one of A..H");
  if (!(min_frequency > 0 && max_frequency > min_frequency)) return fail("frequency band: 0 < min < max");
  if (!(wheel_track_m > 0 && wheel_track_m < width_m)) return fail("wheel_track_m must be in (0, width_m)");
  if (!(grid_dx_m > 0 && grid_dy_m > 0)) return fail("grid spacings must be > 0");
  if (macrotexture_mm < 0) return fail("macrotexture_mm must be >= 0");
  if (!(transverse_spread_deg >= 0 && transverse_spread_deg <= 80))
    return fail("transverse_spread_deg must be in [0, 80]");
  auto on_road = [&](double x, double y) { return x >= 0 && x <= length_m && std::abs(y) <= width_m / 2; };
  for (const auto& c : cracks) {
    if (c.type != "longitudinal" && c.type != "transverse" && c.type != "alligator")
      return fail("crack type must be longitudinal, transverse or alligator");
    if (!(c.width_mm >= 1 && c.width_mm <= 20)) return fail("crack width_mm must be in [1, 20]");
    if (!(c.depth_mm >= 1 && c.depth_mm <= 100)) return fail("crack depth_mm must be in [1, 100]");
    if (!(c.length_m >= 0.1 && c.length_m <= 50)) return fail("crack length_m must be in [0.1, 50]");
    if (!on_road(c.x_m, c.y_m)) return fail("crack must start on the road");
  }
  for (const auto& g : gravel) {
    if (!on_road(g.x_m, g.y_m)) return fail("gravel must lie on the road");
    if (!(g.radius_m >= 0.05 && g.radius_m <= 2)) return fail("gravel radius_m must be in [0.05, 2]");
    if (!(g.stones_per_m2 > 0 && g.stones_per_m2 <= 20000)) return fail("gravel stones_per_m2 must be in (0, 20000]");
    if (!(g.size_min_mm >= 2 && g.size_max_mm >= g.size_min_mm && g.size_max_mm <= 60))
      return fail("gravel sizes: 2 <= size_min_mm <= size_max_mm <= 60");
  }
  for (const auto& p : patches) {
    if (!on_road(p.x_m, p.y_m)) return fail("patch must lie on the road");
    if (!(p.length_m >= 0.1 && p.width_m >= 0.1)) return fail("patch length_m and width_m must be >= 0.1");
    if (!(std::abs(p.height_mm) <= 30)) return fail("patch height_mm must be in [-30, 30]");
  }
  for (const auto& p : potholes) {
    if (!(p.diameter_m >= 0.15 && p.diameter_m <= 1.0)) return fail("pothole diameter_m must be in [0.15, 1]");
    if (!(p.depth_mm >= 25 && p.depth_mm <= 100)) return fail("pothole depth_mm must be in [25, 100]");
    if (!(p.x_m >= 0 && p.x_m <= length_m && std::abs(p.y_m) <= width_m / 2))
      return fail("pothole must lie on the road");
  }
  return true;
}

double iso8608Gd0(const std::string& iso_class) {
  if (iso_class.size() != 1 || iso_class[0] < 'A' || iso_class[0] > 'H')
    throw std::invalid_argument("ISO 8608 class must be A..H, got '" + iso_class + "'");
  return 16e-6 * std::pow(4.0, iso_class[0] - 'A');
}

std::vector<double> iso8608Profile(const std::string& iso_class, double length_m, double dx_m,
                                   double min_frequency, double max_frequency, std::uint64_t seed) {
  const double gd0 = iso8608Gd0(iso_class), n0 = 0.1;
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> phase(0.0, 2 * M_PI);
  std::vector<double> n, amplitude, phi;
  const int k0 = std::max(1, static_cast<int>(std::ceil(min_frequency / kFrequencyStep - 1e-9)));
  const int k1 = static_cast<int>(std::floor(max_frequency / kFrequencyStep + 1e-9));
  for (int k = k0; k <= k1; ++k) {
    const double nk = k * kFrequencyStep;
    n.push_back(nk);
    amplitude.push_back(std::sqrt(2.0 * gd0 * std::pow(nk / n0, -2.0) * kFrequencyStep));  // ISO 8608 Annex
    phi.push_back(phase(rng));
  }
  const std::size_t samples = static_cast<std::size_t>(std::floor(length_m / dx_m)) + 1;
  std::vector<double> z(samples, 0.0);
  for (std::size_t i = 0; i < samples; ++i) {
    const double x = i * dx_m;
    double s = 0;
    for (std::size_t k = 0; k < n.size(); ++k) s += amplitude[k] * std::cos(2 * M_PI * n[k] * x + phi[k]);
    z[i] = s;
  }
  return z;
}

RoadSurface iso8608Surface(const std::string& iso_class, double min_frequency, double max_frequency,
                           double spread_deg, std::uint64_t seed) {
  // The same amplitudes and phases as iso8608Profile for this seed; angles from their own stream.
  const double gd0 = iso8608Gd0(iso_class), n0 = 0.1;
  std::mt19937_64 rng(seed), angles(seed ^ 0x616e676c65730000ULL);  // "angles"
  std::uniform_real_distribution<double> phase(0.0, 2 * M_PI), theta(-1.0, 1.0);
  RoadSurface surface;
  const int k0 = std::max(1, static_cast<int>(std::ceil(min_frequency / kFrequencyStep - 1e-9)));
  const int k1 = static_cast<int>(std::floor(max_frequency / kFrequencyStep + 1e-9));
  const double spread = spread_deg * M_PI / 180;
  for (int k = k0; k <= k1; ++k) {
    const double nk = k * kFrequencyStep;
    surface.n.push_back(nk);
    surface.amplitude.push_back(std::sqrt(2.0 * gd0 * std::pow(nk / n0, -2.0) * kFrequencyStep));
    surface.phase.push_back(phase(rng));
    surface.m.push_back(nk * std::tan(spread * theta(angles)));
  }
  return surface;
}

Eigen::MatrixXd RoadSurface::evaluate(double x0, double dx, int nx, const std::vector<double>& ys) const {
  // cos(a + b) = cos a cos b - sin a sin b: two matrix products, (nx x K)(K x ny).
  const int K = static_cast<int>(n.size()), ny = static_cast<int>(ys.size());
  Eigen::MatrixXd cx(nx, K), sx(nx, K), cy(K, ny), sy(K, ny);
  for (int k = 0; k < K; ++k) {
    for (int i = 0; i < nx; ++i) {
      const double a = 2 * M_PI * n[k] * (x0 + i * dx) + phase[k];
      cx(i, k) = amplitude[k] * std::cos(a);
      sx(i, k) = amplitude[k] * std::sin(a);
    }
    for (int j = 0; j < ny; ++j) {
      const double b = 2 * M_PI * m[k] * ys[j];
      cy(k, j) = std::cos(b);
      sy(k, j) = std::sin(b);
    }
  }
  Eigen::MatrixXd z = cx * cy;
  z.noalias() -= sx * sy;
  return z;
}

SampledRoadSurface::SampledRoadSurface(const RoadSurface& surface, double x0, double x1, double y0, double y1,
                                       double step_m)
    : x0_(x0), y0_(y0), step_(step_m) {
  std::vector<double> ys;
  for (double y = y0; y <= y1 + 1e-9; y += step_m) ys.push_back(y);
  z_ = surface.evaluate(x0, step_m, static_cast<int>(std::lround((x1 - x0) / step_m)) + 1, ys);
}

double SampledRoadSurface::operator()(double x, double y) const {
  const double u = std::clamp((x - x0_) / step_, 0.0, z_.rows() - 1.001);
  const double v = std::clamp((y - y0_) / step_, 0.0, z_.cols() - 1.001);
  const int i = static_cast<int>(u), j = static_cast<int>(v);
  const double fu = u - i, fv = v - j;
  return (1 - fu) * ((1 - fv) * z_(i, j) + fv * z_(i, j + 1)) + fu * ((1 - fv) * z_(i + 1, j) + fv * z_(i + 1, j + 1));
}

namespace {

struct Segment {
  Eigen::Vector2d a, b;
};

double distanceToSegment(const Eigen::Vector2d& p, const Segment& s) {
  const Eigen::Vector2d d = s.b - s.a;
  const double t = std::clamp((p - s.a).dot(d) / d.squaredNorm(), 0.0, 1.0);
  return (p - s.a - t * d).norm();
}

/// The crack's centre line as segments of at most 5 cm, wandering a little (random walk).
std::vector<Segment> crackSegments(const CrackSpec& c, std::mt19937_64& rng) {
  std::normal_distribution<double> wander(0.0, 0.003);
  std::vector<Segment> out;
  auto polyline = [&](Eigen::Vector2d p, const Eigen::Vector2d& dir, double length) {
    const Eigen::Vector2d side(-dir.y(), dir.x());
    const int steps = std::max(1, static_cast<int>(std::ceil(length / 0.05)));
    for (int k = 0; k < steps; ++k) {
      const Eigen::Vector2d q = p + dir * (length / steps) + side * wander(rng);
      out.push_back({p, q});
      p = q;
    }
  };
  if (c.type == "longitudinal") {
    polyline({c.x_m, c.y_m}, {1.0, 0.0}, c.length_m);
  } else if (c.type == "transverse") {
    polyline({c.x_m, c.y_m - c.length_m / 2}, {0.0, 1.0}, c.length_m);
  } else {  // alligator: edges of a jittered grid of ~15 cm blocks
    const int cells = std::max(2, static_cast<int>(std::round(c.length_m / 0.15)));
    const double h = c.length_m / cells;
    std::uniform_real_distribution<double> jitter(-0.25 * h, 0.25 * h);
    std::vector<Eigen::Vector2d> nodes;
    for (int i = 0; i <= cells; ++i)
      for (int j = 0; j <= cells; ++j)
        nodes.emplace_back(c.x_m - c.length_m / 2 + i * h + jitter(rng), c.y_m - c.length_m / 2 + j * h + jitter(rng));
    auto node = [&](int i, int j) { return nodes[i * (cells + 1) + j]; };
    for (int i = 0; i <= cells; ++i)
      for (int j = 0; j <= cells; ++j) {
        if (i < cells) out.push_back({node(i, j), node(i + 1, j)});
        if (j < cells) out.push_back({node(i, j), node(i, j + 1)});
      }
  }
  return out;
}

}  // namespace

World buildRoadWorld(const RoadWorldOptions& o) {
  const double inf = std::numeric_limits<double>::infinity();
  World world = buildRoadWorldTile(o, -inf, inf, true);
  return world;
}

World buildRoadWorldTile(const RoadWorldOptions& o, double x0, double x1, bool profiles) {
  std::string error;
  if (!o.IsValid(&error)) throw std::invalid_argument(error);
  World world;
  world.type = "road";
  world.materials = {
      {"concrete", {0.42f, 0.41f, 0.39f}, 0.35f, 0.35f, 0.02f},
      {"lane_marking", {0.85f, 0.85f, 0.82f}, 0.70f, 0.10f, 0.10f},  // retroreflective beads
      {"pothole", {0.30f, 0.28f, 0.26f}, 0.30f, 0.45f, 0.0f},
      {"crack", {0.10f, 0.10f, 0.09f}, 0.12f, 0.30f, 0.0f},
      {"patch_asphalt", {0.16f, 0.16f, 0.16f}, 0.15f, 0.30f, 0.05f},
      {"gravel", {0.50f, 0.47f, 0.43f}, 0.45f, 0.25f, 0.02f},
  };
  RoadGeometry& g = world.road;
  g.length_m = o.length_m;
  g.width_m = o.width_m;
  g.wheel_path_y_m[0] = o.wheel_track_m / 2;
  g.wheel_path_y_m[1] = -o.wheel_track_m / 2;
  g.profile_dx_m = o.grid_dx_m;
  g.iso_class = o.iso_class;
  const RoadSurface surface =
      iso8608Surface(o.iso_class, o.min_frequency, o.max_frequency, o.transverse_spread_deg, o.seed * 2 + 1);

  auto potholes_at = [&](double x, double y) {
    double d = 0;
    for (const auto& p : o.potholes) d = std::max(d, potholeDepth(p, x, y));
    return d;
  };
  auto patch_at = [&](double x, double y) -> const PatchSpec* {
    for (const auto& p : o.patches)
      if (std::abs(x - p.x_m) <= p.length_m / 2 && std::abs(y - p.y_m) <= p.width_m / 2) return &p;
    return nullptr;
  };
  auto texture_at = [&](double x, double y) {
    return o.macrotexture_mm * 1e-3 *
           (0.6 * latticeNoise(x, y, 0.006, o.seed) + 0.4 * latticeNoise(x, y, 0.02, o.seed + 1));
  };

  // Grid rows of the whole road, and those of this tile: [x0, x1] (neighbours share a row).
  const int nx = static_cast<int>(std::floor(o.length_m / o.grid_dx_m)) + 1;
  const int row0 = std::isfinite(x0) ? std::clamp(static_cast<int>(std::ceil(x0 / o.grid_dx_m - 1e-9)), 0, nx - 1) : 0;
  const int row1 = std::isfinite(x1) ? std::clamp(static_cast<int>(std::floor(x1 / o.grid_dx_m + 1e-9)), 0, nx - 1) : nx - 1;
  const int rows = row1 - row0 + 1;
  auto in = [&](double x) { return x >= x0 && x < x1; };
  const int ny = static_cast<int>(std::round(o.width_m / o.grid_dy_m)) + 1;
  std::vector<double> ys(ny);
  for (int j = 0; j < ny; ++j) ys[j] = -o.width_m / 2 + j * o.grid_dy_m;
  TriangleMesh& mesh = world.mesh;
  mesh.vertices.resize(std::size_t(rows) * ny);
  // The surface in blocks of rows, in parallel (each block's values do not depend on the split).
  constexpr int kBlock = 512;
  tbb::parallel_for(0, (rows + kBlock - 1) / kBlock, [&](int b) {
    const int i0 = b * kBlock, count = std::min(kBlock, rows - i0);
    const Eigen::MatrixXd z = surface.evaluate((row0 + i0) * o.grid_dx_m, o.grid_dx_m, count, ys);
    for (int r = 0; r < count; ++r) {
      const double x = (row0 + i0 + r) * o.grid_dx_m;
      for (int j = 0; j < ny; ++j) {
        const PatchSpec* patch = patch_at(x, ys[j]);
        const double h = z(r, j) + texture_at(x, ys[j]) - potholes_at(x, ys[j]) + (patch ? patch->height_mm * 1e-3 : 0.0);
        mesh.vertices[std::size_t(i0 + r) * ny + j] = Eigen::Vector3f(float(x), float(ys[j]), float(h));
      }
    }
  });

  // Cracks: cells within reach of a crack are re-meshed at a fraction of its width, their
  // heights bilinear in the cell's corners less the groove; elsewhere two triangles a cell.
  std::vector<std::vector<Segment>> crack_lines;
  std::vector<std::pair<std::size_t, int>> near;  // (cell, crack) pairs within reach
  {
    std::mt19937_64 rng(o.seed ^ 0x637261636b730000ULL);  // "cracks"
    for (std::size_t c = 0; c < o.cracks.size(); ++c) {
      crack_lines.push_back(crackSegments(o.cracks[c], rng));
      const double reach = o.cracks[c].width_mm * 1e-3 / 2 + std::hypot(o.grid_dx_m, o.grid_dy_m);
      for (const auto& seg : crack_lines.back()) {
        const Eigen::Vector2d lo = seg.a.cwiseMin(seg.b).array() - reach, hi = seg.a.cwiseMax(seg.b).array() + reach;
        for (int i = std::max(row0, int(std::floor(lo.x() / o.grid_dx_m))); i <= std::min(row1 - 1, int(hi.x() / o.grid_dx_m)); ++i)
          for (int j = std::max(0, int(std::floor((lo.y() + o.width_m / 2) / o.grid_dy_m)));
               j <= std::min(ny - 2, int((hi.y() + o.width_m / 2) / o.grid_dy_m)); ++j) {
            const Eigen::Vector2d centre((i + 0.5) * o.grid_dx_m, ys[j] + o.grid_dy_m / 2);
            if (distanceToSegment(centre, seg) < reach) near.emplace_back(std::size_t(i - row0) * ny + j, int(c));
          }
      }
    }
    std::sort(near.begin(), near.end());
    near.erase(std::unique(near.begin(), near.end()), near.end());
  }
  auto crack_depth = [&](const Eigen::Vector2d& p, int c) {
    const CrackSpec& spec = o.cracks[c];
    const double half = spec.width_mm * 1e-3 / 2;
    double d = 1e9;
    for (const auto& seg : crack_lines[c]) d = std::min(d, distanceToSegment(p, seg));
    return d >= half ? 0.0 : spec.depth_mm * 1e-3 * (1.0 - (d / half) * (d / half));
  };
  auto cell_material = [&](double x, double y) {
    std::uint16_t m = kSurface;
    if (o.markings && std::abs(std::abs(y) - (o.width_m / 2 - 0.15)) < 0.075) m = kMarking;
    if (patch_at(x, y)) m = kPatch;
    if (potholes_at(x, y) > 0.002) m = kPothole;
    return m;
  };
  std::size_t next_near = 0;
  for (int i = row0; i < row1; ++i)
    for (int j = 0; j + 1 < ny; ++j) {
      const std::size_t a = std::size_t(i - row0) * ny + j;
      const double x = (i + 0.5) * o.grid_dx_m, y = ys[j] + o.grid_dy_m / 2;
      const std::uint16_t m = cell_material(x, y);
      std::vector<int> cracks_here;
      while (next_near < near.size() && near[next_near].first == a) cracks_here.push_back(near[next_near++].second);
      if (cracks_here.empty()) {
        mesh.addQuad(a, a + ny, a + ny + 1, a + 1, m);
        continue;
      }
      double width = 1e9;
      for (int c : cracks_here) width = std::min(width, o.cracks[c].width_mm * 1e-3);
      const double h = std::clamp(width / 2, 0.001, 0.004);
      const int sx = static_cast<int>(std::ceil(o.grid_dx_m / h)), sy = static_cast<int>(std::ceil(o.grid_dy_m / h));
      const Eigen::Vector3f z00 = mesh.vertices[a], z10 = mesh.vertices[a + ny], z01 = mesh.vertices[a + 1],
                            z11 = mesh.vertices[a + ny + 1];
      const std::size_t base = mesh.vertices.size();
      for (int u = 0; u <= sx; ++u)
        for (int v = 0; v <= sy; ++v) {
          const double fu = double(u) / sx, fv = double(v) / sy;
          const Eigen::Vector3d p = ((1 - fu) * (1 - fv) * z00.cast<double>() + fu * (1 - fv) * z10.cast<double>()) +
                                    ((1 - fu) * fv * z01.cast<double>() + fu * fv * z11.cast<double>());
          double groove = 0;
          for (int c : cracks_here) groove = std::max(groove, crack_depth(p.head<2>(), c));
          mesh.addVertex(p - Eigen::Vector3d(0, 0, groove));
        }
      for (int u = 0; u < sx; ++u)
        for (int v = 0; v < sy; ++v) {
          const std::size_t q = base + std::size_t(u) * (sy + 1) + v;
          const Eigen::Vector2d centre = (mesh.vertices[q].head<2>() + mesh.vertices[q + sy + 2].head<2>()).cast<double>() / 2;
          double groove = 0;
          for (int c : cracks_here) groove = std::max(groove, crack_depth(centre, c) / (o.cracks[c].depth_mm * 1e-3));
          mesh.addQuad(q, q + sy + 1, q + sy + 2, q + 1, groove > 0.2 ? static_cast<std::uint16_t>(kCrack) : m);
        }
    }

  // Loose gravel: stones lying on the surface (its height from the grid, bilinear).
  auto height_at = [&](double x, double y) {
    const double u = std::clamp(x / o.grid_dx_m - row0, 0.0, rows - 1.001), v = std::clamp((y + o.width_m / 2) / o.grid_dy_m, 0.0, ny - 1.001);
    const int i = int(u), j = int(v);
    const double fu = u - i, fv = v - j;
    auto z = [&](int a, int b) { return double(mesh.vertices[std::size_t(a) * ny + b].z()); };
    return (1 - fu) * (1 - fv) * z(i, j) + fu * (1 - fv) * z(i + 1, j) + (1 - fu) * fv * z(i, j + 1) + fu * fv * z(i + 1, j + 1);
  };
  {
    std::mt19937_64 rng(o.seed ^ 0x67726176656c0000ULL);  // "gravel"
    for (const auto& gr : o.gravel) {
      std::uniform_real_distribution<double> u(-1.0, 1.0), size(gr.size_min_mm * 1e-3, gr.size_max_mm * 1e-3),
          angle(-M_PI, M_PI);
      const long count = std::lround(M_PI * gr.radius_m * gr.radius_m * gr.stones_per_m2);
      for (long k = 0; k < count; ++k) {
        double dx, dy;
        do dx = u(rng), dy = u(rng);
        while (dx * dx + dy * dy > 1.0);
        const double x = gr.x_m + dx * gr.radius_m, y = gr.y_m + dy * gr.radius_m, sz = size(rng);
        const Eigen::Vector3d axis = Eigen::Vector3d(u(rng), u(rng), u(rng)).normalized();
        Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
        // A stone of another tile still draws its shape, so every tile's stones are the same.
        const bool here = in(x) && x <= row1 * o.grid_dx_m;
        T.translate(Eigen::Vector3d(x, y, here ? height_at(x, y) + 0.25 * sz : 0.0));
        T.rotate(Eigen::AngleAxisd(angle(rng), axis));
        TriangleMesh scratch;
        addStone(here ? mesh : scratch, T, sz, rng, kGravel);
      }
    }
  }

  // Truth: wheel-path profiles (the surface with potholes and patches, without macrotexture),
  // their IRI, the distresses.
  if (profiles) {
    // In blocks of rows: the full-length matrices of a kilometre would take gigabytes.
    Eigen::MatrixXd z(nx, 2);
    for (int i0 = 0; i0 < nx; i0 += 4096) {
      const int count = std::min(4096, nx - i0);
      z.middleRows(i0, count) =
          surface.evaluate(i0 * o.grid_dx_m, o.grid_dx_m, count, {g.wheel_path_y_m[0], g.wheel_path_y_m[1]});
    }
    for (int i = 0; i < nx; ++i) {
      const double x = i * o.grid_dx_m;
      double zz[2];
      for (int w = 0; w < 2; ++w) {
        const PatchSpec* patch = patch_at(x, g.wheel_path_y_m[w]);
        zz[w] = z(i, w) - potholes_at(x, g.wheel_path_y_m[w]) + (patch ? patch->height_mm * 1e-3 : 0.0);
      }
      g.z_left_m.push_back(zz[0]);
      g.z_right_m.push_back(zz[1]);
    }
  }
  if (profiles) {
    g.iri_left_m_per_km = internationalRoughnessIndex(g.z_left_m, o.grid_dx_m);
    g.iri_right_m_per_km = internationalRoughnessIndex(g.z_right_m, o.grid_dx_m);
  }
  const std::size_t per_segment = static_cast<std::size_t>(std::lround(10.0 / o.grid_dx_m));
  for (std::size_t s = 0; profiles && s + per_segment < std::size_t(nx); s += per_segment) {
    const std::vector<double> l(g.z_left_m.begin() + s, g.z_left_m.begin() + s + per_segment + 1);
    const std::vector<double> r(g.z_right_m.begin() + s, g.z_right_m.begin() + s + per_segment + 1);
    g.segment_iri_left.push_back(internationalRoughnessIndex(l, o.grid_dx_m));
    g.segment_iri_right.push_back(internationalRoughnessIndex(r, o.grid_dx_m));
  }
  auto surface_at = [&](double x, double y) { return surface.evaluate(x, 1.0, 1, {y})(0, 0); };
  auto add_defect = [&](const std::string& type, const std::string& kind, const Eigen::Vector3d& p, double height_mm,
                        double size_m) {
    TrueDefect d;
    d.id = static_cast<int>(world.defects.size());
    d.type = type;
    d.kind = kind;
    d.position = p;
    d.height_mm = height_mm;
    d.size_m = size_m;
    world.defects.push_back(d);
  };
  for (const auto& p : o.potholes)
    add_defect("pothole", "", {p.x_m, p.y_m, surface_at(p.x_m, p.y_m) - p.depth_mm * 1e-3}, -p.depth_mm, p.diameter_m);
  for (std::size_t c = 0; c < o.cracks.size(); ++c) {
    // Its position: the middle of its centre line, at the groove's bottom.
    const auto& lines = crack_lines[c];
    const Eigen::Vector2d mid = o.cracks[c].type == "alligator" ? Eigen::Vector2d(o.cracks[c].x_m, o.cracks[c].y_m)
                                                                 : lines[lines.size() / 2].a;
    // A network's centre need not lie on one of its cracks: its position is on the surface.
    const double z = surface_at(mid.x(), mid.y()) - (o.cracks[c].type == "alligator" ? 0.0 : o.cracks[c].depth_mm * 1e-3);
    add_defect("crack", o.cracks[c].type, {mid.x(), mid.y(), z},
               -o.cracks[c].depth_mm, o.cracks[c].length_m);
    world.defects.back().width_mm = o.cracks[c].width_mm;
  }
  for (const auto& gr : o.gravel)
    add_defect("loose_gravel", "", {gr.x_m, gr.y_m, surface_at(gr.x_m, gr.y_m)}, gr.size_max_mm, 2 * gr.radius_m);
  for (const auto& p : o.patches)
    add_defect("patch", "", {p.x_m, p.y_m, surface_at(p.x_m, p.y_m) + p.height_mm * 1e-3}, p.height_mm, p.length_m);
  return world;
}

}  // namespace scanbench
