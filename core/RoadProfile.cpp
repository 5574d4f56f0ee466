#include "core/RoadProfile.hpp"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <limits>
#include <unordered_map>

#include "core/Error.hpp"

namespace scanbench {

bool RoadProfileOptions::IsValid(std::string* error) const {
  std::string e;
  if (!(sample_m > 0 && sample_m <= 0.1)) e = "sample_m must be in (0, 0.1]";
  else if (!(band_half_width_m > 0 && band_half_width_m <= 0.2)) e = "band_half_width_m must be in (0, 0.2]";
  else if (min_points < 1) e = "min_points must be >= 1";
  else if (!(segment_m > 0)) e = "segment_m must be > 0";
  else if (!(keep_m > band_half_width_m && keep_m <= 2.0)) e = "keep_m must exceed band_half_width_m and be at most 2 m";
  else if (!iri.IsValid(&e)) e = "iri: " + e;
  if (!e.empty() && error) *error = e;
  return e.empty();
}

std::vector<double> segmentIri(const std::vector<double>& z, double dx, double segment_m, const IriOptions& options) {
  std::vector<double> out;
  const std::size_t per = static_cast<std::size_t>(std::lround(segment_m / dx));
  for (std::size_t s = 0; per > 0 && s + per < z.size(); s += per)
    out.push_back(internationalRoughnessIndex(std::vector<double>(z.begin() + s, z.begin() + s + per + 1), dx, options));
  return out;
}

namespace {

constexpr double kPathStep_m = 0.1;        ///< centre path vertex spacing
constexpr double kPathSmoothing_m = 0.5;   ///< ... each the mean of the path within this
constexpr double kPathEnd_m = 1.0;         ///< and it goes on straight this far at both ends

}  // namespace

void PlaneSums::add(const Eigen::Vector3f& p) {
  if (n == 0) origin = p.cast<double>();
  const Eigen::Vector3d q = p.cast<double>() - origin;
  const Eigen::Vector3d row(1.0, q.x(), q.y());
  A += row * row.transpose();
  b += row * q.z();
  ++n;
}

Eigen::Vector3d PlaneSums::plane() const {
  const Eigen::Vector3d k = A.ldlt().solve(b);  // about the first point
  return {origin.z() + k(0) - k(1) * origin.x() - k(2) * origin.y(), k(1), k(2)};
}

Eigen::Vector3d fitReferencePlane(const std::vector<MapPoint>& map) {
  PlaneSums sums;
  for (const auto& p : map) sums.add(p.position);
  return sums.plane();
}

namespace {

/// The rig's centre path on the plane as a polyline with arc length, extended 1 m straight at
/// both ends so that ground seen before the first frame and after the last has a station.
struct CentrePath {
  std::vector<Eigen::Vector2d> xy;
  std::vector<double> s;  ///< arc length at each vertex (0 at the first frame)

  Eigen::Vector2d at(double station) const {
    const auto it = std::upper_bound(s.begin(), s.end(), station);
    const std::size_t k = std::clamp<std::size_t>(std::size_t(it - s.begin()), 1, s.size() - 1) - 1;
    const double u = (station - s[k]) / (s[k + 1] - s[k]);
    return xy[k] + u * (xy[k + 1] - xy[k]);
  }
  Eigen::Vector2d left(std::size_t segment) const {
    const Eigen::Vector2d t = (xy[segment + 1] - xy[segment]).normalized();
    return {-t.y(), t.x()};
  }
};

double median(std::vector<float>& v) {
  const std::size_t h = v.size() / 2;
  std::nth_element(v.begin(), v.begin() + h, v.end());
  double m = v[h];
  if (v.size() % 2 == 0) m = 0.5 * (m + *std::max_element(v.begin(), v.begin() + h));
  return m;
}

/// The profiles from the map's points near the wheel paths (`map`: all of them, or at least
/// those) and the map's plane.
RoadProfiles measure(const std::vector<Eigen::Vector3f>& map, const Eigen::Vector3d& plane,
                     const std::vector<Trajectory>& camera_paths, const std::vector<std::string>& camera_names,
                     const RoadProfileOptions& options) {
  std::string error;
  if (!options.IsValid(&error)) throw std::invalid_argument("road profile: " + error);
  if (camera_paths.empty() || camera_paths.size() != camera_names.size())
    throw std::invalid_argument("road profile: one name per camera path");
  const std::size_t frames = camera_paths[0].size();
  if (frames < 2) throw InputError("road profile: fewer than 2 frames");
  for (const auto& p : camera_paths)
    if (p.size() != frames) throw InputError("road profile: the cameras' trajectories differ in length");

  RoadProfiles out;
  out.plane = plane;
  out.sample_m = options.sample_m;
  const double a = out.plane(0), b = out.plane(1), c = out.plane(2);
  auto residual = [&](const Eigen::Vector3f& p) { return p.z() - (a + b * p.x() + c * p.y()); };

  // Centre path: the mean of the cameras' positions, smoothed over a metre of travel and
  // resampled every 10 cm (a point a metre to the side of a path's kink would otherwise find no
  // station, or two, as the segments' normals fan out at the kink).
  std::vector<Eigen::Vector2d> raw_xy;
  std::vector<double> raw_s;
  double max_offset = 0.0;
  for (std::size_t k = 0; k < frames; ++k) {
    Eigen::Vector2d m = Eigen::Vector2d::Zero();
    for (const auto& p : camera_paths) m += p[k].T.translation().head<2>();
    m /= double(camera_paths.size());
    for (const auto& p : camera_paths) max_offset = std::max(max_offset, (p[k].T.translation().head<2>() - m).norm());
    if (raw_xy.empty() || (m - raw_xy.back()).norm() >= 1e-3) {
      raw_s.push_back(raw_xy.empty() ? 0.0 : raw_s.back() + (m - raw_xy.back()).norm());
      raw_xy.push_back(m);
    }
  }
  if (raw_xy.size() < 2 || raw_s.back() < 2 * kPathStep_m)
    throw InputError("road profile: the rig moved " + std::to_string(raw_s.back()) + " m, too little for a profile");
  CentrePath path;
  {
    const int steps = int(std::ceil(raw_s.back() / kPathStep_m));
    std::size_t lo = 0, hi = 0;
    for (int j = 0; j <= steps; ++j) {
      const double sj = std::min(raw_s.back(), j * kPathStep_m);
      // A window symmetric about the vertex, narrowed at the ends (a one-sided mean would
      // move the path's ends inwards).
      const double half = std::min({kPathSmoothing_m, sj, raw_s.back() - sj});
      while (raw_s[lo] < sj - half - 1e-12) ++lo;
      while (hi + 1 < raw_s.size() && raw_s[hi + 1] <= sj + half + 1e-12) ++hi;
      while (hi > lo && raw_s[hi] > sj + half + 1e-12) --hi;
      Eigen::Vector2d m = Eigen::Vector2d::Zero();
      if (hi < lo) {  // frames farther apart than the window: between the two about it
        const std::size_t k = std::min(lo, raw_s.size() - 1);
        const std::size_t k0 = k == 0 ? 0 : k - 1;
        const double u = raw_s[k] > raw_s[k0] ? (sj - raw_s[k0]) / (raw_s[k] - raw_s[k0]) : 0.0;
        m = raw_xy[k0] + std::clamp(u, 0.0, 1.0) * (raw_xy[k] - raw_xy[k0]);
      } else {
        for (std::size_t i = lo; i <= hi; ++i) m += raw_xy[i];
        m /= double(hi - lo + 1);
      }
      if (!path.xy.empty() && (m - path.xy.back()).norm() < 1e-6) continue;
      path.s.push_back(path.xy.empty() ? 0.0 : path.s.back() + (m - path.xy.back()).norm());
      path.xy.push_back(m);
    }
    if (path.xy.size() < 2) throw InputError("road profile: the rig's path has no length");
    const std::size_t n = path.xy.size();
    const Eigen::Vector2d t0 = (path.xy[1] - path.xy[0]).normalized();
    const Eigen::Vector2d t1 = (path.xy[n - 1] - path.xy[n - 2]).normalized();
    path.xy.insert(path.xy.begin(), path.xy.front() - kPathEnd_m * t0);
    path.s.insert(path.s.begin(), -kPathEnd_m);
    path.xy.push_back(path.xy.back() + kPathEnd_m * t1);
    path.s.push_back(path.s.back() + kPathEnd_m);
  }
  const std::size_t segments = path.xy.size() - 1;
  const double reach = max_offset + kPathSmoothing_m + options.band_half_width_m;

  // Segments hashed into square cells, each under every cell its reach touches.
  const double cell = 0.5;
  auto key = [](long i, long j) { return (std::uint64_t(std::uint32_t(i)) << 32) | std::uint32_t(j); };
  std::unordered_map<std::uint64_t, std::vector<std::uint32_t>> grid;
  for (std::size_t k = 0; k < segments; ++k) {
    const Eigen::Vector2d lo = path.xy[k].cwiseMin(path.xy[k + 1]).array() - reach;
    const Eigen::Vector2d hi = path.xy[k].cwiseMax(path.xy[k + 1]).array() + reach;
    for (long i = long(std::floor(lo.x() / cell)); i <= long(std::floor(hi.x() / cell)); ++i)
      for (long j = long(std::floor(lo.y() / cell)); j <= long(std::floor(hi.y() / cell)); ++j)
        grid[key(i, j)].push_back(std::uint32_t(k));
  }
  // A point's station and signed offset (left positive) from the nearest segment.
  auto project = [&](const Eigen::Vector2d& q, double* s, double* d) {
    const auto it = grid.find(key(long(std::floor(q.x() / cell)), long(std::floor(q.y() / cell))));
    if (it == grid.end()) return false;
    double best = std::numeric_limits<double>::infinity();
    for (const std::uint32_t k : it->second) {
      const Eigen::Vector2d e = path.xy[k + 1] - path.xy[k];
      const double len = path.s[k + 1] - path.s[k];
      const double u = std::clamp((q - path.xy[k]).dot(e) / (len * len), 0.0, 1.0);
      const double dist = (q - path.xy[k] - u * e).norm();
      if (dist < best) {
        best = dist;
        *s = path.s[k] + u * len;
        *d = (q - path.xy[k]).dot(path.left(k));
      }
    }
    return true;
  };

  // Each camera's wheel path: its mean offset from the centre path; and how far the camera
  // strays from it.
  std::vector<double> lateral(camera_paths.size(), 0.0);
  for (std::size_t cam = 0; cam < camera_paths.size(); ++cam) {
    int counted = 0;
    for (const auto& pose : camera_paths[cam]) {
      double s = 0, d = 0;
      if (project(pose.T.translation().head<2>(), &s, &d)) lateral[cam] += d, ++counted;
    }
    lateral[cam] /= std::max(1, counted);
    for (const auto& pose : camera_paths[cam]) {
      double s = 0, d = 0;
      if (project(pose.T.translation().head<2>(), &s, &d))
        out.max_track_offset_m = std::max(out.max_track_offset_m, std::abs(d - lateral[cam]));
    }
  }

  // Every map point near a wheel path: its station and elevation above the plane.
  struct Sample {
    double s;
    float z;
  };
  std::vector<std::vector<Sample>> near(camera_paths.size());
  for (const auto& p : map) {
    double s = 0, d = 0;
    if (!project(p.head<2>().cast<double>(), &s, &d)) continue;
    for (std::size_t cam = 0; cam < lateral.size(); ++cam)
      if (std::abs(d - lateral[cam]) <= options.band_half_width_m)
        near[cam].push_back({s, static_cast<float>(residual(p))});
  }

  // Stations: every sample_m over the span all wheel paths saw.
  double s_lo = std::numeric_limits<double>::infinity(), s_hi = -s_lo;
  for (const auto& v : near) {
    if (v.empty()) throw InputError("road profile: no map point under a wheel path");
    for (const auto& x : v) s_lo = std::min(s_lo, x.s), s_hi = std::max(s_hi, x.s);
  }
  const double dx = options.sample_m;
  const long i0 = long(std::floor(s_lo / dx)), n = long(std::floor(s_hi / dx)) - i0 + 1;
  std::vector<std::vector<double>> z(lateral.size(), std::vector<double>(n, std::nan("")));
  for (std::size_t cam = 0; cam < lateral.size(); ++cam) {
    std::vector<std::vector<float>> bins(n);
    for (const auto& x : near[cam]) bins[std::min(n - 1, long(std::floor(x.s / dx)) - i0)].push_back(x.z);
    for (long i = 0; i < n; ++i)
      if (int(bins[i].size()) >= options.min_points) z[cam][i] = median(bins[i]);
  }
  // Keep the stations from the first every path measured to the last every path measured.
  long first = 0, last = n - 1;
  auto all_measured = [&](long i) {
    for (const auto& v : z)
      if (std::isnan(v[i])) return false;
    return true;
  };
  while (first < n && !all_measured(first)) ++first;
  while (last > first && !all_measured(last)) --last;
  if (first >= last || (last - first) * dx < options.iri.smoothing_m + 2 * dx)
    throw InputError("road profile: the wheel paths share too short a measured stretch");

  // A sample is the median of its bin: it stands at the bin's centre.
  out.station0_m = (i0 + first + 0.5) * dx;
  for (long i = first; i <= last; ++i) {
    const Eigen::Vector2d xy = path.at((i0 + i + 0.5) * dx);
    out.centre_map.emplace_back(xy.x(), xy.y(), a + b * xy.x() + c * xy.y());
  }
  for (std::size_t cam = 0; cam < lateral.size(); ++cam) {
    WheelPathProfile w;
    w.camera = camera_names[cam];
    w.lateral_m = lateral[cam];
    w.z_m.assign(z[cam].begin() + first, z[cam].begin() + last + 1);
    // Interpolate the stations with too few points between their measured neighbours.
    std::size_t measured = 0;
    for (std::size_t i = 0, prev = 0; i < w.z_m.size(); ++i) {
      if (std::isnan(w.z_m[i])) continue;
      ++measured;
      for (std::size_t j = prev + 1; j < i; ++j)
        w.z_m[j] = w.z_m[prev] + (w.z_m[i] - w.z_m[prev]) * double(j - prev) / double(i - prev);
      prev = i;
    }
    w.coverage = double(measured) / double(w.z_m.size());
    w.iri_m_per_km = internationalRoughnessIndex(w.z_m, dx, options.iri);
    w.segment_iri_m_per_km = segmentIri(w.z_m, dx, options.segment_m, options.iri);
    out.paths.push_back(std::move(w));
  }
  std::stable_sort(out.paths.begin(), out.paths.end(),
                   [](const WheelPathProfile& l, const WheelPathProfile& r) { return l.lateral_m > r.lateral_m; });
  return out;
}

std::uint64_t gridKey(long i, long j) { return (std::uint64_t(std::uint32_t(i)) << 32) | std::uint32_t(j); }
constexpr double kTrackCell_m = 0.5;

}  // namespace

RoadProfiles measureRoadProfiles(const std::vector<MapPoint>& map, const std::vector<Trajectory>& camera_paths,
                                 const std::vector<std::string>& camera_names, const RoadProfileOptions& options) {
  if (map.size() < 3) throw InputError("road profile: the map has fewer than 3 points");
  std::vector<Eigen::Vector3f> points;
  points.reserve(map.size());
  for (const auto& p : map) points.push_back(p.position);
  return measure(points, fitReferencePlane(map), camera_paths, camera_names, options);
}

RoadProfileBuilder::RoadProfileBuilder(const RoadProfileOptions& options) : o_(options) {
  std::string error;
  if (!o_.IsValid(&error)) throw std::invalid_argument("road profile: " + error);
}

void RoadProfileBuilder::addCameraPosition(std::size_t camera, const Eigen::Vector3d& position) {
  if (tracks_.size() <= camera) tracks_.resize(camera + 1);
  auto& track = tracks_[camera];
  const Eigen::Vector2d q = position.head<2>();
  if (!track.empty() && (q - track.back()).norm() < 1e-4) return;
  track.push_back(q);
  // The segment to the new position (or the position alone) under every cell within keep_m.
  const Eigen::Vector2d a = track.size() > 1 ? track[track.size() - 2] : q;
  const Eigen::Vector2d lo = a.cwiseMin(q).array() - o_.keep_m, hi = a.cwiseMax(q).array() + o_.keep_m;
  // Each end's direction over half a metre of track, as the smoothed centre path has it.
  if (ends_.size() < tracks_.size()) ends_.resize(tracks_.size());
  if (track.size() >= 2) {
    std::size_t a = 1, b = track.size() - 2;
    while (a + 1 < track.size() && (track[a] - track[0]).norm() < kPathSmoothing_m) ++a;
    while (b > 0 && (track.back() - track[b]).norm() < kPathSmoothing_m) --b;
    ends_[camera] = {(track[a] - track[0]).normalized(), (track.back() - track[b]).normalized()};
  }
  const std::uint32_t segment = std::uint32_t(track.size() - 1);
  for (long i = long(std::floor(lo.x() / kTrackCell_m)); i <= long(std::floor(hi.x() / kTrackCell_m)); ++i)
    for (long j = long(std::floor(lo.y() / kTrackCell_m)); j <= long(std::floor(hi.y() / kTrackCell_m)); ++j)
      grid_[gridKey(i, j)].emplace_back(std::uint32_t(camera), segment);
}

bool RoadProfileBuilder::nearTrack(const Eigen::Vector2d& q) const {
  auto near = [&](const Eigen::Vector2d& a, const Eigen::Vector2d& b) {
    const Eigen::Vector2d e = b - a;
    const double l2 = e.squaredNorm();
    const double u = l2 > 0 ? std::clamp((q - a).dot(e) / l2, 0.0, 1.0) : 0.0;
    return (q - a - u * e).squaredNorm() <= o_.keep_m * o_.keep_m;
  };
  const auto it = grid_.find(gridKey(long(std::floor(q.x() / kTrackCell_m)), long(std::floor(q.y() / kTrackCell_m))));
  if (it != grid_.end())
    for (const auto& [cam, k] : it->second)
      if (near(k > 0 ? tracks_[cam][k - 1] : tracks_[cam][k], tracks_[cam][k])) return true;
  // The ground seen before a track's first position and after its last: the profile's centre
  // path goes on straight there (measure()), so the tracks do here.
  for (std::size_t cam = 0; cam < tracks_.size(); ++cam) {
    const auto& t = tracks_[cam];
    if (t.size() < 2) continue;
    const auto& [t0, t1] = ends_[cam];
    if (near(t[0] - kPathEnd_m * t0, t[0]) || near(t.back(), t.back() + kPathEnd_m * t1)) return true;
  }
  return false;
}

void RoadProfileBuilder::add(const std::vector<MapPoint>& points) {
  for (const MapPoint& p : points) {
    sums_.add(p.position);
    if (nearTrack(p.position.head<2>().cast<double>())) kept_.push_back(p.position);
  }
}

RoadProfiles RoadProfileBuilder::finish(const std::vector<Trajectory>& camera_paths,
                                        const std::vector<std::string>& camera_names) const {
  if (sums_.n < 3) throw InputError("road profile: the map has fewer than 3 points");
  RoadProfiles out = measure(kept_, sums_.plane(), camera_paths, camera_names, o_);
  // A point the wheel path takes lies within the band of it, and so within the band and the
  // camera's stray of the camera's track: every such point was kept while that fits keep_m.
  if (out.max_track_offset_m + o_.band_half_width_m > o_.keep_m)
    throw InputError("road profile: a camera strays " + std::to_string(out.max_track_offset_m) +
                     " m from its wheel path, beyond the " + std::to_string(o_.keep_m) +
                     " m of map kept along its track (roughness.keep_mm)");
  return out;
}

}  // namespace scanbench
