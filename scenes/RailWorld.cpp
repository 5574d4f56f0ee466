#include "scenes/RailWorld.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>
#include <set>
#include <stdexcept>
#include <tuple>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include "scenes/MeshShapes.hpp"
#include "scenes/RailProfile.hpp"

namespace scanbench {

namespace {

constexpr double kIn = 0.0254;
// Timber tie 7 x 9 in x 8 ft 6 in; tie plate ~14 x 7.75 x 0.75 in; cut spike 5/8 in shank.
constexpr double kTieHeight = 7 * kIn, kTieWidth = 9 * kIn, kTieLength = 102 * kIn;
constexpr double kPlateLength = 14 * kIn, kPlateWidth = 7.75 * kIn, kPlateThickness = 0.75 * kIn;
constexpr double kShank = 0.625 * kIn, kShankDepth = 5.5 * kIn, kSpikeHole = 0.6875 * kIn;
constexpr double kHeadLength = 1.375 * kIn, kHeadWidth = 1.0 * kIn, kHeadHeight = 0.625 * kIn;
constexpr double kSpikeStagger = 0.045;   // gauge and field spikes offset along the tie
constexpr double kBedZ = -0.045;          // ballast bed surface in the cribs (tie top = 0)
constexpr double kShoulderY = 1.35, kShoulderToeY = 2.2, kShoulderToeZ = -0.45;

double bedHeight(double y) {
  const double a = std::abs(y);
  if (a <= kShoulderY) return kBedZ;
  const double s = std::min(1.0, (a - kShoulderY) / (kShoulderToeY - kShoulderY));
  return kBedZ + s * (kShoulderToeZ - kBedZ);
}

std::vector<Material> railMaterials() {
  return {
      // The running surface is polished by the wheels: a strong mirror-like component.
      {"rail_head", {0.62f, 0.62f, 0.64f}, 0.55f, 0.10f, 0.40f},
      {"rail_web", {0.36f, 0.22f, 0.13f}, 0.30f, 0.35f},
      {"tie", {0.28f, 0.21f, 0.15f}, 0.25f, 0.45f},
      {"tie_plate", {0.24f, 0.20f, 0.18f}, 0.28f, 0.30f, 0.02f},
      {"spike", {0.33f, 0.21f, 0.14f}, 0.28f, 0.30f},
      {"ballast_bed", {0.34f, 0.32f, 0.30f}, 0.35f, 0.50f},
      {"ballast_stone_gray", {0.48f, 0.47f, 0.45f}, 0.45f, 0.25f},
      {"ballast_stone_dark", {0.30f, 0.29f, 0.28f}, 0.35f, 0.25f},
      {"ballast_stone_warm", {0.50f, 0.42f, 0.36f}, 0.45f, 0.25f},
      {"ballast_stone_light", {0.62f, 0.61f, 0.58f}, 0.55f, 0.25f},
      {"joint_bar", {0.30f, 0.20f, 0.14f}, 0.30f, 0.30f, 0.02f},
      {"foreign_object", {0.55f, 0.50f, 0.42f}, 0.50f, 0.25f},
      // Leaves reflect strongly in the near infrared (the red edge), weakly in visible red.
      {"vegetation", {0.16f, 0.38f, 0.10f}, 0.60f, 0.30f},
  };
}

}  // namespace

bool RailWorldOptions::IsValid(std::string* error) const {
  auto fail = [&](const std::string& e) {
    if (error) *error = e;
    return false;
  };
  if (!(length_m >= 1.0 && length_m <= 2000.0)) return fail("length_m must be in [1, 2000]");
  if (section != "115RE" && section != "136RE") return fail("section must be 115RE or 136RE");
  if (!(gauge_m > 1.0 && gauge_m < 1.8)) return fail("gauge_m must be in (1.0, 1.8)");
  if (!(tie_spacing_m >= 0.4 && tie_spacing_m <= 0.8)) return fail("tie_spacing_m must be in [0.4, 0.8]");
  if (!(stone_min_m > 0 && stone_max_m >= stone_min_m)) return fail("stone sizes: 0 < min <= max");
  if (ballast_stones_per_m2 < 0) return fail("ballast_stones_per_m2 must be >= 0");
  if (joint_bar_in != 24 && joint_bar_in != 36) return fail("joint_bar_in must be 24 or 36");
  if (!(joint_dip_m >= 0 && joint_dip_m <= 0.01)) return fail("joint_dip_m must be in [0, 0.01]");
  if (!(joint_dip_length_m >= 0.1 && joint_dip_length_m <= 2.0 && joint_dip_length_m < rail_length_m))
    return fail("joint_dip_length_m must be in [0.1, 2] and shorter than a rail");
  if (!(rail_cant_n == 0 || (rail_cant_n >= 10 && rail_cant_n <= 100)))
    return fail("rail_cant_n must be 0 (upright) or in [10, 100] (1:N)");
  std::string alignment_error;
  if (!alignment.IsValid(length_m, &alignment_error)) return fail("alignment: " + alignment_error);
  const int ties = static_cast<int>(railTiePositions(*this).size());
  auto check_spike = [&](const SpikeRef& s, const char* what) {
    if (s.tie < 0 || s.tie >= ties)
      return fail(std::string(what) + " tie " + std::to_string(s.tie) + " outside 0.." + std::to_string(ties - 1));
    if (s.rail < 0 || s.rail > 1 || s.spike < 0 || s.spike > 1)
      return fail(std::string(what) + ": rail must be 0/1 and spike 0/1");
    return true;
  };
  for (const auto& s : missing_spikes)
    if (!check_spike(s, "missing spike")) return false;
  if (grass_tufts_per_m2 < 0 || grass_tufts_per_m2 > 200) return fail("grass_tufts_per_m2 must be in [0, 200]");
  for (const auto& gw : gauge_widening) {
    if (!(gw.x_m >= 0 && gw.length_m >= 0.5 && gw.x_m + gw.length_m <= length_m))
      return fail("gauge widening must lie on the track and be at least 0.5 m long");
    if (!(gw.widening_mm >= 2 && gw.widening_mm <= 50)) return fail("gauge widening_mm must be in [2, 50]");
    if (gw.rail < 0 || gw.rail > 1) return fail("gauge widening rail must be left or right");
  }
  const int joints = static_cast<int>(railJointPositions(*this).size());
  for (const auto& b : missing_bolts) {
    if (!joint_bars) return fail("missing bolts need joint bars");
    if (b.joint < 0 || b.joint >= joints)
      return fail("missing bolt joint " + std::to_string(b.joint) + " outside 0.." + std::to_string(joints - 1) +
                  " (this track has " + std::to_string(joints) + " joints)");
    const int bolts = joint_bar_in == 36 ? 6 : 4;
    if (b.rail < 0 || b.rail > 1 || b.bolt < 0 || b.bolt >= bolts)
      return fail("missing bolt: rail 0/1, bolt 0.." + std::to_string(bolts - 1));
  }
  for (const auto& v : vegetation) {
    if (!(v.x_m >= 0 && v.x_m <= length_m && std::abs(v.y_m) <= 2.0))
      return fail("vegetation must stand on the track (0 <= x <= length, |y| <= 2 m)");
    if (!(v.height_mm >= 10 && v.height_mm <= 1000)) return fail("vegetation height_mm must be in [10, 1000]");
  }
  for (const auto& go : gauge_objects) {
    if (!(go.x_m >= 0 && go.x_m <= length_m)) return fail("gauge object x_m outside the track");
    if (!(std::abs(go.y_m) <= gauge_m / 2 - 0.05)) return fail("gauge object must lie between the rails");
    if (!(go.size_mm >= 10 && go.size_mm <= 300)) return fail("gauge object size_mm must be in [10, 300]");
  }
  for (const auto& o : railhead_objects) {
    if (!(o.x_m >= 0 && o.x_m <= length_m)) return fail("railhead object x_m outside the track");
    if (o.rail < 0 || o.rail > 1) return fail("railhead object rail must be left or right");
    if (!(o.size_mm >= 5 && o.size_mm <= 200)) return fail("railhead object size_mm must be in [5, 200]");
  }
  for (const auto& s : raised_spikes) {
    if (s.tie < 0 || s.tie >= ties)
      return fail("raised spike tie " + std::to_string(s.tie) + " outside 0.." + std::to_string(ties - 1));
    if (s.rail < 0 || s.rail > 1) return fail("raised spike rail must be left or right");
    if (s.spike < 0 || s.spike > 1) return fail("raised spike index must be 0 (gauge) or 1 (field)");
    if (!(s.height_mm > 0 && s.height_mm <= 100)) return fail("raised spike height_mm must be in (0, 100]");
  }
  return true;
}

std::vector<double> railJointPositions(const RailWorldOptions& o) {
  std::vector<double> x;
  for (double j = o.first_joint_x_m; j < o.length_m; j += o.rail_length_m) x.push_back(j);
  return x;
}

std::vector<double> railTiePositions(const RailWorldOptions& o) {
  std::mt19937_64 rng(o.seed ^ 0x7469657300000000ULL);  // "ties"
  std::uniform_real_distribution<double> jitter(-o.tie_spacing_jitter_m, o.tie_spacing_jitter_m);
  std::vector<double> x;
  for (double c = 0.3; c <= o.length_m - 0.3; c += o.tie_spacing_m) x.push_back(c + jitter(rng));
  return x;
}

std::vector<SpikeRef> randomSpikes(int count, std::uint64_t seed, int tie_count,
                                   const std::vector<SpikeRef>& exclude) {
  std::mt19937_64 rng(seed);
  std::uniform_int_distribution<int> tie(0, tie_count - 1), bit(0, 1);
  std::set<std::tuple<int, int, int>> used;
  for (const auto& e : exclude) used.insert({e.tie, e.rail, e.spike});
  std::vector<SpikeRef> out;
  const int possible = tie_count * 4 - static_cast<int>(used.size());
  while (static_cast<int>(out.size()) < std::min(count, possible)) {
    SpikeRef s{tie(rng), bit(rng), bit(rng)};
    if (used.insert({s.tie, s.rail, s.spike}).second) out.push_back(s);
  }
  return out;
}

namespace {

/// A hexagonal prism (bolt head or nut) across `width_m` flats, `height_m` long along the y
/// axis of `T` (its centre).
void addHexAlongY(TriangleMesh& mesh, const Eigen::Isometry3d& T, double width_m, double height_m,
                  std::uint16_t material) {
  std::vector<Eigen::Vector2d> hex;
  const double r = width_m / std::sqrt(3.0);
  for (int k = 0; k < 6; ++k) hex.emplace_back(r * std::cos(k * M_PI / 3), r * std::sin(k * M_PI / 3));
  TriangleMesh prism;
  addExtrusion(prism, hex, -height_m / 2, height_m / 2, 0, 0, std::vector<std::uint16_t>(6, material), material);
  // The extrusion runs along x: turn it onto y.
  mesh.append(prism, T * Eigen::AngleAxisd(M_PI / 2, Eigen::Vector3d::UnitZ()));
}

/// Where a rail stands: its section (y across from the web, z up from the base) turned about
/// the base centre by `angle` (the tie plate's cant, head towards the gauge) and placed with its
/// base centre at (base_y, z0) in track coordinates.
struct RailSeat {
  double base_y = 0.0, z0 = kPlateThickness, angle = 0.0;
  Eigen::Vector2d toTrack(double yp, double zp) const {
    const double c = std::cos(angle), s = std::sin(angle);
    return {base_y + yp * c - zp * s, z0 + yp * s + zp * c};
  }
  /// Frame at station x of the section point (yp, zp), turned with the rail.
  Eigen::Isometry3d frame(double x, double yp, double zp) const {
    Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
    const Eigen::Vector2d q = toTrack(yp, zp);
    T.translate(Eigen::Vector3d(x, q.x(), q.y()));
    T.rotate(Eigen::AngleAxisd(angle, Eigen::Vector3d::UnitX()));
    return T;
  }
  /// Height of the plate's seat (the canted plane the base stands on) at track y.
  double plateTop(double y) const { return z0 + (y - base_y) * std::tan(angle); }
};

/// A tie plate centred under `seat` at station x: its top follows the seat's cant, square spike
/// holes of `hole_half_m` at `holes` (x, y) go through it to the tie.
void addTiePlate(TriangleMesh& mesh, const RailSeat& seat, double x,
                 const std::vector<Eigen::Vector2d>& holes, double hole_half_m) {
  std::vector<double> xs = {x - kPlateWidth / 2, x + kPlateWidth / 2};
  std::vector<double> ys = {seat.base_y - kPlateLength / 2, seat.base_y + kPlateLength / 2};
  for (const auto& h : holes) {
    xs.push_back(h.x() - hole_half_m), xs.push_back(h.x() + hole_half_m);
    ys.push_back(h.y() - hole_half_m), ys.push_back(h.y() + hole_half_m);
  }
  for (auto* v : {&xs, &ys}) {
    std::sort(v->begin(), v->end());
    v->erase(std::unique(v->begin(), v->end()), v->end());
  }
  const std::size_t nx = xs.size(), ny = ys.size();
  auto inHole = [&](double px, double py) {
    for (const auto& h : holes)
      if (std::abs(px - h.x()) < hole_half_m && std::abs(py - h.y()) < hole_half_m) return true;
    return false;
  };
  std::vector<std::size_t> top(nx * ny), bottom(nx * ny);
  for (std::size_t i = 0; i < nx; ++i)
    for (std::size_t j = 0; j < ny; ++j) {
      top[i * ny + j] = mesh.addVertex({xs[i], ys[j], seat.plateTop(ys[j])});
      bottom[i * ny + j] = mesh.addVertex({xs[i], ys[j], 0.0});
    }
  auto T = [&](std::size_t i, std::size_t j) { return top[i * ny + j]; };
  auto B = [&](std::size_t i, std::size_t j) { return bottom[i * ny + j]; };
  for (std::size_t i = 0; i + 1 < nx; ++i)
    for (std::size_t j = 0; j + 1 < ny; ++j) {
      const bool hole = inHole((xs[i] + xs[i + 1]) / 2, (ys[j] + ys[j + 1]) / 2);
      if (!hole) {
        mesh.addQuad(T(i, j), T(i + 1, j), T(i + 1, j + 1), T(i, j + 1), kTiePlate);
        continue;
      }
      // Walls of the hole, facing into it, down to the tie.
      if (!inHole(xs[i] - 1e-6, (ys[j] + ys[j + 1]) / 2))
        mesh.addQuad(B(i, j), B(i, j + 1), T(i, j + 1), T(i, j), kTiePlate);
      if (!inHole(xs[i + 1] + 1e-6, (ys[j] + ys[j + 1]) / 2))
        mesh.addQuad(B(i + 1, j), T(i + 1, j), T(i + 1, j + 1), B(i + 1, j + 1), kTiePlate);
      if (!inHole((xs[i] + xs[i + 1]) / 2, ys[j] - 1e-6))
        mesh.addQuad(B(i, j), T(i, j), T(i + 1, j), B(i + 1, j), kTiePlate);
      if (!inHole((xs[i] + xs[i + 1]) / 2, ys[j + 1] + 1e-6))
        mesh.addQuad(B(i, j + 1), B(i + 1, j + 1), T(i + 1, j + 1), T(i, j + 1), kTiePlate);
    }
  // Outer walls, outward.
  for (std::size_t j = 0; j + 1 < ny; ++j) {
    mesh.addQuad(B(0, j), T(0, j), T(0, j + 1), B(0, j + 1), kTiePlate);
    mesh.addQuad(B(nx - 1, j), B(nx - 1, j + 1), T(nx - 1, j + 1), T(nx - 1, j), kTiePlate);
  }
  for (std::size_t i = 0; i + 1 < nx; ++i) {
    mesh.addQuad(B(i, 0), B(i + 1, 0), T(i + 1, 0), T(i, 0), kTiePlate);
    mesh.addQuad(B(i, ny - 1), T(i, ny - 1), T(i + 1, ny - 1), B(i + 1, ny - 1), kTiePlate);
  }
}

/// The generator of 1 m strip k (starting at x = k) for one kind of part.
std::mt19937_64 stripGenerator(std::uint64_t seed, std::uint64_t salt, long k) {
  std::uint64_t z = seed ^ salt ^ (std::uint64_t(k) * 0x9E3779B97F4A7C15ULL);
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
  return std::mt19937_64(z ^ (z >> 31));
}

/// A tuft of `blades` grass blades (thin triangles) rooted around `root`, up to `height_m` tall;
/// returns the highest blade tip.
Eigen::Vector3d addTuft(TriangleMesh& mesh, const Eigen::Vector3d& root, double height_m,
                        int blades, std::mt19937_64& rng) {
  std::uniform_real_distribution<double> u(-1.0, 1.0), h(0.5, 1.0), a(-M_PI, M_PI);
  Eigen::Vector3d top = root;
  for (int b = 0; b < blades; ++b) {
    const Eigen::Vector3d base = root + Eigen::Vector3d(0.02 * u(rng), 0.02 * u(rng), 0.0);
    const double angle = a(rng), len = height_m * h(rng), width = 0.004;
    const Eigen::Vector3d side(std::cos(angle) * width, std::sin(angle) * width, 0.0);
    const Eigen::Vector3d tip = base + Eigen::Vector3d(0.3 * len * u(rng), 0.3 * len * u(rng), len);
    mesh.addTriangle(mesh.addVertex(base - side), mesh.addVertex(base + side), mesh.addVertex(tip), kVegetation);
    if (tip.z() > top.z()) top = tip;
  }
  return top;
}

}  // namespace

World buildRailWorld(const RailWorldOptions& o) {
  return buildRailWorldTile(o, -std::numeric_limits<double>::infinity(), std::numeric_limits<double>::infinity());
}

World buildRailWorldTile(const RailWorldOptions& o, double x0, double x1) {
  // A part belongs to the tile of its station (a tie's centre, a stone's centre, a joint);
  // rails and the bed are cut at the tile's ends. Every random draw is made whichever tile is
  // built, or comes from a generator of its own 1 m strip, so tiles put together are the world.
  auto in = [&](double x) { return x >= x0 && x < x1; };
  for (double bound : {x0, x1})
    if (std::isfinite(bound) && bound != std::round(bound))
      throw std::invalid_argument("tile bounds must be whole metres (" + std::to_string(bound) + ")");
  TriangleMesh scratch;  // parts of other tiles, built for their truth and dropped
  std::string error;
  if (!o.IsValid(&error)) throw std::invalid_argument(error);
  World world;
  world.type = "rail";
  world.materials = railMaterials();
  const RailProfile profile = makeRailProfile(o.section);

  RailGeometry& g = world.rail;
  g.length_m = o.length_m;
  g.gauge_m = o.gauge_m;
  g.head_width_m = profile.head_width_m;
  g.rail_height_m = profile.height_m;
  // Each rail stands on its plates canted 1:N towards the gauge. Gauge is measured between
  // the heads' inner faces at their widest; the crown's top is where the wheels run.
  const double cant = o.rail_cant_n > 0 ? std::atan(1.0 / o.rail_cant_n) : 0.0;
  RailSeat seats[2];
  std::vector<Eigen::Vector2d> sections[2];
  for (int r = 0; r < 2; ++r) {
    const double f = r == 0 ? 1.0 : -1.0;  // outwards (field side) along y
    RailSeat& seat = seats[r];
    seat.angle = f * cant;
    double inner = 1e9, outer = -1e9, top = -1e9;
    for (const auto& v : profile.vertices) {
      const Eigen::Vector2d q = seat.toTrack(v.x(), v.y());  // base_y = 0 for now
      sections[r].push_back(q - Eigen::Vector2d(0.0, seat.z0));
      if (v.y() < profile.fishing_top_m) continue;  // the head only
      inner = std::min(inner, f * q.x()), outer = std::max(outer, f * q.x());
      top = std::max(top, q.y());
    }
    seat.base_y = f * (o.gauge_m / 2 - inner);
    g.rail_center_y_m[r] = seat.base_y + f * (inner + outer) / 2;
    g.rail_top_z_m = top;
  }
  g.joint_gap_m = o.joint_gap_m;
  g.joint_dip_m = o.joint_dip_m;
  g.joint_dip_length_m = o.joint_dip_length_m;
  g.joint_x_m = railJointPositions(o);
  g.tie_x_m = railTiePositions(o);
  g.alignment = TrackAlignment(o.alignment, o.length_m);
  // On a curve, long parts are cut into pieces short enough to follow it (sagitta of a 25 cm
  // chord at 50 m radius: 0.16 mm) before every vertex is mapped from track to world.
  const double max_piece_m = g.alignment.identity() ? 1e9 : 0.25;

  TriangleMesh& mesh = world.mesh;
  // Rails, in pieces between joint gaps, extending half a metre past both ends of the track.
  std::vector<std::uint16_t> edge_material;
  for (bool head : profile.is_head) edge_material.push_back(head ? kRailHead : kRailWeb);
  std::vector<double> cuts = {-0.5};
  for (double j : g.joint_x_m) {
    cuts.push_back(j - o.joint_gap_m / 2);
    cuts.push_back(j + o.joint_gap_m / 2);
  }
  cuts.push_back(o.length_m + 0.5);
  for (int r = 0; r < 2; ++r) {
    // Pieces between joint gaps, split again where a widening starts or ends.
    const double outwards = g.rail_center_y_m[r] > 0 ? 1.0 : -1.0;
    for (std::size_t k = 0; k + 1 < cuts.size(); k += 2) {
      std::vector<double> splits = {cuts[k], cuts[k + 1]};
      for (const auto& gw : o.gauge_widening)
        if (gw.rail == r)
          for (double x : {gw.x_m, gw.x_m + gw.length_m})
            if (x > cuts[k] && x < cuts[k + 1]) splits.push_back(x);
      std::sort(splits.begin(), splits.end());
      for (std::size_t s = 0; s + 1 < splits.size(); ++s) {
        const double mid = (splits[s] + splits[s + 1]) / 2;
        double shift = 0;
        for (const auto& gw : o.gauge_widening)
          if (gw.rail == r && mid > gw.x_m && mid < gw.x_m + gw.length_m) shift = gw.widening_mm * 1e-3;
        const double a = std::max(splits[s], x0), b = std::min(splits[s + 1], x1);
        if (!(b > a)) continue;
        // Pieces end on a grid of stations common to every tile; through a joint's dip on
        // a 5 cm grid, each piece sloped between the sag at its ends.
        std::vector<double> ends = {a};
        for (double x = (std::floor(a / max_piece_m) + 1) * max_piece_m; x < b; x += max_piece_m) ends.push_back(x);
        if (g.joint_dip_m > 0)
          for (double j : g.joint_x_m)
            for (double x = std::ceil((j - g.joint_dip_length_m / 2) / 0.05) * 0.05; x < j + g.joint_dip_length_m / 2;
                 x += 0.05)
              if (x > a && x < b) ends.push_back(x);
        ends.push_back(b);
        std::sort(ends.begin(), ends.end());
        ends.erase(std::unique(ends.begin(), ends.end(), [](double u, double v) { return v - u < 1e-6; }), ends.end());
        for (std::size_t p = 0; p + 1 < ends.size(); ++p)
          addExtrusion(mesh, sections[r], ends[p], ends[p + 1], seats[r].base_y + outwards * shift,
                       seats[r].z0 + g.railDip(ends[p]), edge_material, kRailWeb, seats[r].z0 + g.railDip(ends[p + 1]));
      }
    }
  }
  for (const auto& gw : o.gauge_widening) {
    TrueDefect d;
    d.id = static_cast<int>(world.defects.size());
    d.type = "gauge_widening";
    const double outwards = g.rail_center_y_m[gw.rail] > 0 ? 1.0 : -1.0;
    d.position = {gw.x_m + gw.length_m / 2, g.rail_center_y_m[gw.rail] + outwards * gw.widening_mm * 1e-3,
                  g.rail_top_z_m};
    d.height_mm = gw.widening_mm;
    d.size_m = gw.length_m;
    d.rail = gw.rail;
    world.defects.push_back(d);
  }

  // Joint bars (24 in with 4 bolts or 36 in with 6) on both sides of the web at every joint,
  // turned with the rail; bolt heads on the field side, nuts on the gauge side.
  if (o.joint_bars) {
    const bool long_bar = o.joint_bar_in == 36;
    const double bar_length = (long_bar ? 36 : 24) * kIn, bar_thickness = 0.025;
    const double z0 = profile.fishing_bottom_m + 0.004, z1 = profile.fishing_top_m - 0.004;
    const std::vector<double> bolt_x = long_bar ? std::vector<double>{-13.5, -7.5, -2.5, 2.5, 7.5, 13.5}
                                                : std::vector<double>{-7.5, -2.5, 2.5, 7.5};
    for (std::size_t ji = 0; ji < g.joint_x_m.size(); ++ji)
      for (int r = 0; r < 2; ++r)
        for (double side : {-1.0, 1.0}) {
          const double j = g.joint_x_m[ji];
          TriangleMesh& part = in(j) ? mesh : scratch;
          const RailSeat& seat = seats[r];
          addBox(part, seat.frame(j, side * (profile.web_thickness_m / 2 + bar_thickness / 2), (z0 + z1) / 2),
                 {bar_length / 2, bar_thickness / 2, (z1 - z0) / 2}, kJointBar);
          const bool field = side * g.rail_center_y_m[r] > 0;
          const double outer = side * (profile.web_thickness_m / 2 + bar_thickness + 0.008);
          for (int b = 0; b < static_cast<int>(bolt_x.size()); ++b) {
            bool missing = false;
            for (const auto& m : o.missing_bolts) missing |= m.joint == int(ji) && m.rail == r && m.bolt == b;
            const Eigen::Isometry3d at = seat.frame(j + bolt_x[b] * kIn, outer, (z0 + z1) / 2);
            if (!missing) {
              addHexAlongY(part, at, field ? 1.5 * kIn : 1.25 * kIn, field ? 0.016 : 0.022, kJointBar);
            } else if (field) {  // one truth entry per bolt: its axis in the web, head to nut
              TrueDefect d;
              d.id = static_cast<int>(world.defects.size());
              d.type = "missing_bolt";
              d.position = seat.frame(j + bolt_x[b] * kIn, 0.0, (z0 + z1) / 2).translation();
              d.size_m = 2 * std::abs(outer) + 0.016 + 0.022;
              d.rail = r;
              world.defects.push_back(d);
            }
          }
        }
  }

  // Ties, plates and spikes.
  std::mt19937_64 rng(o.seed ^ 0x7370696b65730000ULL);  // "spikes"
  std::uniform_real_distribution<double> skew(-o.tie_skew_deg, o.tie_skew_deg);
  for (std::size_t t = 0; t < g.tie_x_m.size(); ++t) {
    const double x = g.tie_x_m[t];
    scratch = TriangleMesh{};
    TriangleMesh& part = in(x) ? mesh : scratch;
    Eigen::Isometry3d T_tie = Eigen::Isometry3d::Identity();
    T_tie.translate(Eigen::Vector3d(x, 0, -kTieHeight / 2));
    T_tie.rotate(Eigen::AngleAxisd(skew(rng) * M_PI / 180, Eigen::Vector3d::UnitZ()));
    addBox(part, T_tie, {kTieWidth / 2, kTieLength / 2, kTieHeight / 2}, kTie);
    for (int r = 0; r < 2; ++r) {
      const RailSeat& seat = seats[r];
      const double f = r == 0 ? 1.0 : -1.0;
      // Spikes stand just off the base's edges: gauge (s = 0) before the tie centre, field after
      // it; each side's other hole stays empty, as on a real plate.
      double shank_y[2], head_bottom_nominal[2];
      for (int s = 0; s < 2; ++s) {
        const double side = s == 0 ? -f : f;  // along y
        double reach = 0.0;
        for (double zp : {0.0, profile.base_edge_thickness_m})
          reach = std::max(reach, side * (seat.toTrack(side * profile.base_width_m / 2, zp).x() - seat.base_y));
        shank_y[s] = seat.base_y + side * (reach + kShank / 2 + 0.001);
        head_bottom_nominal[s] = seat.toTrack(side * profile.base_width_m / 2, profile.base_edge_thickness_m).y();
      }
      std::vector<Eigen::Vector2d> holes;
      for (int s = 0; s < 2; ++s)
        for (double dx : {-kSpikeStagger, kSpikeStagger}) holes.emplace_back(x + dx, shank_y[s]);
      addTiePlate(part, seat, x, holes, kSpikeHole / 2);
      for (int s = 0; s < 2; ++s) {
        bool missing = false;
        for (const auto& m : o.missing_spikes) missing |= m.tie == int(t) && m.rail == r && m.spike == s;
        const double side = s == 0 ? -f : f;
        const double sx = x + (s == 0 ? -kSpikeStagger : kSpikeStagger);
        double raise = 0.0;
        for (const auto& spec : o.raised_spikes)
          if (spec.tie == int(t) && spec.rail == r && spec.spike == s) raise = spec.height_mm * 1e-3;
        // The head's lip overhangs the rail base; it rests on the base flange's edge.
        const double head_bottom = head_bottom_nominal[s] + raise;
        const double head_y = shank_y[s] - side * (kHeadLength - kShank) / 2;
        if (missing) {
          TrueDefect d;
          d.id = static_cast<int>(world.defects.size());
          d.type = "missing_spike";
          d.position = {sx, head_y, head_bottom + kHeadHeight};
          d.tie = static_cast<int>(t);
          d.rail = r;
          d.spike = s;
          world.defects.push_back(d);
          continue;
        }
        const std::size_t first_triangle = part.triangles.size();
        const double shank_top = head_bottom + 0.002;
        const double shank_bottom = seat.z0 - kShankDepth + raise;
        Eigen::Isometry3d T_shank = Eigen::Isometry3d::Identity();
        T_shank.translate(Eigen::Vector3d(sx, shank_y[s], (shank_top + shank_bottom) / 2));
        addBox(part, T_shank, {kShank / 2, kShank / 2, (shank_top - shank_bottom) / 2}, kSpike);
        Eigen::Isometry3d T_head = Eigen::Isometry3d::Identity();
        T_head.translate(Eigen::Vector3d(sx, head_y, head_bottom + kHeadHeight / 2));
        addBox(part, T_head, {kHeadWidth / 2, kHeadLength / 2, kHeadHeight / 2}, kSpike);
        if (raise > 0) {
          TrueDefect d;
          d.id = static_cast<int>(world.defects.size());
          d.type = "raised_spike";
          d.position = {sx, head_y, head_bottom + kHeadHeight};
          d.height_mm = raise * 1e3;
          d.tie = static_cast<int>(t);
          d.rail = r;
          d.spike = s;
          part.markObject(first_triangle, static_cast<std::uint16_t>(d.id + 1));
          world.defects.push_back(d);
        }
      }
    }
  }

  // Foreign objects: stones lying on a railhead, or in the gauge on a tie's top or on the
  // crib's ballast among its stones. The truth of each is its highest vertex: a point on its
  // surface that a camera can see.
  {
    std::mt19937_64 object_rng(o.seed ^ 0x6f626a6563747300ULL);  // "objects"
    auto place = [&](double x, double y, double ground, double size_mm, int rail, const char* where) {
      const double size = size_mm * 1e-3;
      Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
      T.translate(Eigen::Vector3d(x, y, ground + 0.3 * size));
      TriangleMesh& part = in(x) ? mesh : scratch;
      const std::size_t first_vertex = part.vertices.size(), first_triangle = part.triangles.size();
      addStone(part, T, size, object_rng, kForeignObject);
      Eigen::Vector3f top = part.vertices[first_vertex];
      for (std::size_t i = first_vertex; i < part.vertices.size(); ++i)
        if (part.vertices[i].z() > top.z()) top = part.vertices[i];
      TrueDefect d;
      d.id = static_cast<int>(world.defects.size());
      d.type = "foreign_object";
      d.position = top.cast<double>();
      d.height_mm = (d.position.z() - ground) * 1e3;
      d.rail = rail;
      d.kind = where;
      part.markObject(first_triangle, static_cast<std::uint16_t>(d.id + 1));
      world.defects.push_back(d);
    };
    for (const auto& obj : o.railhead_objects)
      place(obj.x_m, g.rail_center_y_m[obj.rail], g.rail_top_z_m + g.railDip(obj.x_m), obj.size_mm, obj.rail, "railhead");
    for (const auto& obj : o.gauge_objects) {
      bool on_tie = false;
      for (double tx : g.tie_x_m) on_tie |= std::abs(tx - obj.x_m) < kTieWidth / 2;
      place(obj.x_m, obj.y_m, on_tie ? 0.0 : kBedZ, obj.size_mm, -1, "gauge");
    }
  }

  // Vegetation: weeds as defects, grass tufts as background.
  {
    std::mt19937_64 grass(o.seed ^ 0x6772617373000000ULL);  // "grass"
    for (const auto& v : o.vegetation) {
      const Eigen::Vector3d root(v.x_m, v.y_m, std::abs(v.y_m) < kTieLength / 2 ? 0.0 : bedHeight(v.y_m));
      TrueDefect d;
      d.id = static_cast<int>(world.defects.size());
      d.type = "vegetation";
      TriangleMesh& part = in(v.x_m) ? mesh : scratch;
      const std::size_t first_triangle = part.triangles.size();
      d.position = addTuft(part, root, v.height_mm * 1e-3, 40, grass);
      part.markObject(first_triangle, static_cast<std::uint16_t>(d.id + 1));
      d.height_mm = (d.position.z() - root.z()) * 1e3;
      world.defects.push_back(d);
    }
    for (long k = static_cast<long>(std::floor(std::max(x0, -0.3))); k < std::min(x1, o.length_m + 0.3); ++k) {
      const double a = std::max(double(k), -0.3), b = std::min(k + 1.0, o.length_m + 0.3);
      if (!(b > a)) continue;
      std::mt19937_64 strip = stripGenerator(o.seed, 0x6772617373000000ULL, k);  // "grass"
      std::uniform_real_distribution<double> gx(a, b), gy(-2.0, 2.0), gh(0.03, 0.12);
      const long tufts = std::lround((b - a) * 4.0 * o.grass_tufts_per_m2);
      for (long n = 0; n < tufts; ++n) {
        const double x = gx(strip), y = gy(strip), height = gh(strip);
        // Grass grows in the cribs and on the shoulders, not through the ties.
        bool on_tie = false;
        if (std::abs(y) < kTieLength / 2)
          for (double tx : g.tie_x_m) on_tie |= std::abs(tx - x) < kTieWidth / 2;
        TriangleMesh& part = in(x) ? mesh : scratch;
        if (!on_tie) addTuft(part, {x, y, bedHeight(y) + 0.02}, height, 8, strip);
      }
      scratch = TriangleMesh{};
    }
  }

  // Ballast: a bed with sloped shoulders, and individual stones on it.
  {
    const double bed0 = std::max(x0, -0.6), bed1 = std::min(x1, o.length_m + 0.6);
    std::vector<double> ends = {bed0};
    for (double x = (std::floor(bed0 / (2 * max_piece_m)) + 1) * 2 * max_piece_m; x < bed1; x += 2 * max_piece_m)
      ends.push_back(x);
    ends.push_back(bed1);
    const double ys[] = {-kShoulderToeY, -kShoulderY, kShoulderY, kShoulderToeY};
    std::size_t a[4], b[4];
    if (bed1 > bed0)
      for (int i = 0; i < 4; ++i) a[i] = mesh.addVertex({bed0, ys[i], bedHeight(ys[i])});
    for (std::size_t k = 1; k < ends.size() && bed1 > bed0; ++k) {
      const double x = ends[k];
      for (int i = 0; i < 4; ++i) b[i] = mesh.addVertex({x, ys[i], bedHeight(ys[i])});
      for (int i = 0; i < 3; ++i) mesh.addQuad(a[i], a[i + 1], b[i + 1], b[i], kBallastBed);
      std::copy(b, b + 4, a);
    }
  }
  // Stones, strip by strip (1 m along the track, each its own generator).
  for (long k = static_cast<long>(std::floor(std::max(x0, -0.4))); k < std::min(x1, o.length_m + 0.4); ++k) {
    const double a = std::max(double(k), -0.4), b = std::min(k + 1.0, o.length_m + 0.4);
    if (!(b > a)) continue;
    std::mt19937_64 stones = stripGenerator(o.seed, 0x62616c6c61737400ULL, k);  // "ballast"
    std::uniform_real_distribution<double> ux(a, b), uy(-1.9, 1.9), usize(o.stone_min_m, o.stone_max_m),
        ulift(0.05, 0.45), uangle(-M_PI, M_PI);
    std::uniform_int_distribution<int> ukind(0, 3);
    const long candidates = std::lround((b - a) * 3.8 * o.ballast_stones_per_m2);
    for (long n = 0; n < candidates; ++n) {
      const double x = ux(stones), y = uy(stones), size = usize(stones), lift = ulift(stones);
      const Eigen::Vector3d axis = Eigen::Vector3d(uangle(stones), uangle(stones), uangle(stones)).normalized();
      const double angle = uangle(stones);
      const auto kind = static_cast<std::uint16_t>(kStone0 + ukind(stones));
      bool under_tie = false;
      if (std::abs(y) < kTieLength / 2 + 0.3 * size) {
        const auto it = std::lower_bound(g.tie_x_m.begin(), g.tie_x_m.end(), x);
        for (auto c : {it, it == g.tie_x_m.begin() ? it : it - 1})
          if (c != g.tie_x_m.end() && std::abs(*c - x) < kTieWidth / 2 + 0.25 * size) under_tie = true;
      }
      if (under_tie) continue;  // the same in every tile: tie positions are global
      Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
      T.translate(Eigen::Vector3d(x, y, bedHeight(y) + lift * size));
      T.rotate(Eigen::AngleAxisd(angle, axis));
      // The stone's shape draws from the generator too: make it even when another tile has it.
      TriangleMesh& part = in(x) ? mesh : scratch;
      addStone(part, T, size, stones, kind);
      if (&part == &scratch) scratch = TriangleMesh{};
    }
  }

  // Track coordinates to the world: each vertex by the alignment's frame at its own station.
  if (!g.alignment.identity()) {
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, mesh.vertices.size(), 4096),
                      [&](const tbb::blocked_range<std::size_t>& range) {
                        for (std::size_t i = range.begin(); i != range.end(); ++i)
                          mesh.vertices[i] = g.alignment.toWorld(mesh.vertices[i].cast<double>()).cast<float>();
                      });
    for (auto& d : world.defects) d.position = g.alignment.toWorld(d.position);
  }
  return world;
}

}  // namespace scanbench
