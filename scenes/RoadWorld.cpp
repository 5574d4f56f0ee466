#include "scenes/RoadWorld.hpp"

#include <algorithm>
#include <cmath>
#include <random>
#include <stdexcept>

#include "core/Roughness.hpp"

namespace scanbench {

namespace {

constexpr double kFrequencyStep = 0.01;  // cycles/m: the series repeats every 100 m
enum RoadMaterial : std::uint16_t { kSurface = 0, kMarking, kPothole };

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

World buildRoadWorld(const RoadWorldOptions& o) {
  std::string error;
  if (!o.IsValid(&error)) throw std::invalid_argument(error);
  World world;
  world.type = "road";
  world.materials = {
      {"concrete", {0.42f, 0.41f, 0.39f}, 0.35f, 0.35f},
      {"lane_marking", {0.85f, 0.85f, 0.82f}, 0.70f, 0.10f},
      {"pothole", {0.30f, 0.28f, 0.26f}, 0.30f, 0.45f},
  };
  RoadGeometry& g = world.road;
  g.length_m = o.length_m;
  g.width_m = o.width_m;
  g.wheel_path_y_m[0] = o.wheel_track_m / 2;
  g.wheel_path_y_m[1] = -o.wheel_track_m / 2;
  g.profile_dx_m = o.grid_dx_m;
  g.iso_class = o.iso_class;
  // Independent profiles on the two wheel paths, linear across the lane between them.
  const auto left = iso8608Profile(o.iso_class, o.length_m, o.grid_dx_m, o.min_frequency, o.max_frequency, o.seed * 2 + 1);
  const auto right = iso8608Profile(o.iso_class, o.length_m, o.grid_dx_m, o.min_frequency, o.max_frequency, o.seed * 2 + 2);
  auto base = [&](std::size_t i, double y) {
    const double t = std::clamp((y - g.wheel_path_y_m[1]) / o.wheel_track_m, 0.0, 1.0);
    return t * left[i] + (1 - t) * right[i];
  };
  auto potholes_at = [&](double x, double y) {
    double d = 0;
    for (const auto& p : o.potholes) d = std::max(d, potholeDepth(p, x, y));
    return d;
  };

  const std::size_t nx = left.size();
  const int ny = static_cast<int>(std::round(o.width_m / o.grid_dy_m)) + 1;
  TriangleMesh& mesh = world.mesh;
  mesh.vertices.reserve(nx * ny);
  for (std::size_t i = 0; i < nx; ++i) {
    const double x = i * o.grid_dx_m;
    for (int j = 0; j < ny; ++j) {
      const double y = -o.width_m / 2 + j * o.grid_dy_m;
      const double texture = o.macrotexture_mm * 1e-3 *
                             (0.6 * latticeNoise(x, y, 0.006, o.seed) + 0.4 * latticeNoise(x, y, 0.02, o.seed + 1));
      mesh.addVertex({x, y, base(i, y) + texture - potholes_at(x, y)});
    }
  }
  for (std::size_t i = 0; i + 1 < nx; ++i)
    for (int j = 0; j + 1 < ny; ++j) {
      const double x = (i + 0.5) * o.grid_dx_m, y = -o.width_m / 2 + (j + 0.5) * o.grid_dy_m;
      std::uint16_t m = kSurface;
      if (o.markings && std::abs(std::abs(y) - (o.width_m / 2 - 0.15)) < 0.075) m = kMarking;
      if (potholes_at(x, y) > 0.002) m = kPothole;
      const std::size_t a = i * ny + j;
      mesh.addQuad(a, a + ny, a + ny + 1, a + 1, m);
    }

  // Truth: wheel-path profiles (with potholes, without macrotexture), their IRI, the potholes.
  for (std::size_t i = 0; i < nx; ++i) {
    const double x = i * o.grid_dx_m;
    g.z_left_m.push_back(left[i] - potholes_at(x, g.wheel_path_y_m[0]));
    g.z_right_m.push_back(right[i] - potholes_at(x, g.wheel_path_y_m[1]));
  }
  g.iri_left_m_per_km = internationalRoughnessIndex(g.z_left_m, o.grid_dx_m);
  g.iri_right_m_per_km = internationalRoughnessIndex(g.z_right_m, o.grid_dx_m);
  const std::size_t per_segment = static_cast<std::size_t>(std::lround(10.0 / o.grid_dx_m));
  for (std::size_t s = 0; s + per_segment < nx; s += per_segment) {
    const std::vector<double> l(g.z_left_m.begin() + s, g.z_left_m.begin() + s + per_segment + 1);
    const std::vector<double> r(g.z_right_m.begin() + s, g.z_right_m.begin() + s + per_segment + 1);
    g.segment_iri_left.push_back(internationalRoughnessIndex(l, o.grid_dx_m));
    g.segment_iri_right.push_back(internationalRoughnessIndex(r, o.grid_dx_m));
  }
  for (const auto& p : o.potholes) {
    TrueDefect d;
    d.id = static_cast<int>(world.defects.size());
    d.type = "pothole";
    const std::size_t i = std::min(nx - 1, static_cast<std::size_t>(std::lround(p.x_m / o.grid_dx_m)));
    d.position = {p.x_m, p.y_m, base(i, p.y_m) - p.depth_mm * 1e-3};
    d.height_mm = -p.depth_mm;
    d.size_m = p.diameter_m;
    world.defects.push_back(d);
  }
  return world;
}

}  // namespace scanbench
