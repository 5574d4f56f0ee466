#include "core/LodChangeDetector.hpp"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <numeric>
#include <unordered_map>
#include <unordered_set>

#include "core/DisjointSets.hpp"

namespace scanbench {

bool LodChangeOptions::IsValid(std::string* error) const {
  std::string e;
  if (!(max_distance_m > 0 && registration_sigma_m >= 0 && confidence_z > 0 && min_change_m >= 0))
    e = "max_distance_m and confidence_z must be > 0, registration_sigma_m and min_change_m >= 0";
  else if (!(min_observation_fraction >= 0 && min_observation_fraction <= 1) || min_observations < 1 || min_frames < 1)
    e = "min_observation_fraction must be in [0, 1], min_observations and min_frames >= 1";
  else if (!(coverage_cell_m > 0 && coverage_margin_cells >= 0 && coverage_min_fraction >= 0 && coverage_min_fraction <= 1))
    e = "coverage cell must be > 0, margin >= 0, fraction in [0, 1]";
  else if (!(min_missing_height_m >= 0 && displacement_link_m >= 0 && top_surface_radius_m > 0 && top_surface_tolerance_m >= 0))
    e = "missing height, displacement link and top surface limits out of range";
  else if (!(cluster_link_m > 0 && min_cluster_points >= 1 && spike_max_extent_m > 0 && fragment_link_m >= 0))
    e = "cluster link, size and spike extent must be > 0, fragment link >= 0";
  else if (!(min_backed_fraction >= 0 && min_backed_fraction <= 1 && backing_depth_m > 0 && backing_radius_m > 0))
    e = "min_backed_fraction must be in [0, 1], backing depth and radius > 0";
  else if (!(min_missing_views >= 0 && min_missing_views <= 1000))
    e = "min_missing_views must be in [0, 1000]";
  else if (!(fallback_noise_m >= 0))
    e = "fallback_noise_m must be >= 0";
  else if (!(tail_ratio >= 0 && tail_ratio <= 1 && max_tail_fraction >= 0 && max_tail_fraction <= 1 && voxel_m > 0))
    e = "tail ratio and fraction must be in [0, 1], voxel_m > 0";
  if (!e.empty() && error) *error = e;
  return e.empty();
}

namespace {

std::uint32_t minObservations(const std::vector<MapPoint>& points, const LodChangeOptions& o) {
  std::vector<std::uint32_t> counts;
  counts.reserve(points.size());
  for (const auto& m : points) counts.push_back(m.observations);
  if (counts.empty()) return o.min_observations;
  std::nth_element(counts.begin(), counts.begin() + counts.size() / 2, counts.end());
  // A map read from a PLY without the counts has 1 everywhere: nothing to filter by.
  if (counts[counts.size() / 2] <= 1) return 1;
  return std::max(o.min_observations, std::uint32_t(std::lround(o.min_observation_fraction * counts[counts.size() / 2])));
}

/// Where the other cloud saw the ground, in (x, y) cells, for the points of this cloud. A point
/// is covered when the other cloud saw its own cell and nearly all of this cloud's points
/// within the margin lie in cells the other saw too. At the end of the other's footprint half
/// of them do not; a hole both clouds share (a railhead that saturates straight below the
/// camera, an occlusion shadow) takes nothing away, where the thesis detector's test (every
/// cell within the margin) refuses everything beside it.
class Coverage {
 public:
  Coverage(const std::vector<MapPoint>& self, const std::vector<MapPoint>& other, double cell, int margin,
           double min_fraction)
      : inv_(1.0 / cell) {
    std::unordered_set<std::uint64_t> seen_by_other;
    std::unordered_map<std::uint64_t, std::uint32_t> self_points;
    for (const auto& m : other) seen_by_other.insert(key(cellOf(m.position.x()), cellOf(m.position.y())));
    for (const auto& m : self) ++self_points[key(cellOf(m.position.x()), cellOf(m.position.y()))];
    // Decided once per cell of this cloud (its points then share the answer).
    for (const auto& [k, n] : self_points) {
      const std::int64_t x = std::int32_t(std::uint32_t(k >> 32)), y = std::int32_t(std::uint32_t(k));
      if (!seen_by_other.count(k)) continue;
      std::uint64_t total = 0, seen = 0;
      for (int dx = -margin; dx <= margin; ++dx)
        for (int dy = -margin; dy <= margin; ++dy) {
          const auto it = self_points.find(key(x + dx, y + dy));
          if (it == self_points.end()) continue;
          total += it->second;
          if (seen_by_other.count(it->first)) seen += it->second;
        }
      if (double(seen) >= min_fraction * double(total)) covered_.insert(k);
    }
  }
  /// For the points of `self`.
  bool covers(const Eigen::Vector3d& p) const { return covered_.count(key(cellOf(p.x()), cellOf(p.y()))) > 0; }

 private:
  std::int64_t cellOf(double v) const { return std::int64_t(std::floor(v * inv_)); }
  static std::uint64_t key(std::int64_t x, std::int64_t y) {
    return (std::uint64_t(std::uint32_t(std::int32_t(x))) << 32) | std::uint32_t(std::int32_t(y));
  }
  double inv_;
  std::unordered_set<std::uint64_t> covered_;
};

/// How many frames saw the place around each point of a cloud: the most any voxel counted in its
/// (x, y) cell and the 8 cells around (0 when the cloud does not count frames). A voxel alone
/// can count one frame where its place was seen by many (a spike's head has normals in few
/// frames; points scatter over voxel boundaries), but where one frame saw all of a 3 x 3 block
/// of cells only one view measured the place.
class PlaceFrames {
 public:
  PlaceFrames(const std::vector<MapPoint>& cloud, double cell) : inv_(1.0 / cell) {
    std::unordered_map<std::uint64_t, std::uint32_t> per_cell;
    for (const auto& m : cloud) {
      std::uint32_t& f = per_cell[key(cellOf(m.position.x()), cellOf(m.position.y()))];
      f = std::max(f, m.frames);
    }
    for (const auto& [k, f] : per_cell) {
      const std::int64_t x = std::int32_t(std::uint32_t(k >> 32)), y = std::int32_t(std::uint32_t(k));
      std::uint32_t most = 0;
      for (int dx = -1; dx <= 1; ++dx)
        for (int dy = -1; dy <= 1; ++dy) {
          const auto it = per_cell.find(key(x + dx, y + dy));
          if (it != per_cell.end()) most = std::max(most, it->second);
        }
      frames_[k] = most;
    }
  }
  /// Seen in at least `min_frames` frames, or not counted (nor seen by this cloud).
  bool enough(const Eigen::Vector3d& p, std::uint32_t min_frames) const {
    const auto it = frames_.find(key(cellOf(p.x()), cellOf(p.y())));
    return it == frames_.end() || it->second == 0 || it->second >= min_frames;
  }

 private:
  std::int64_t cellOf(double v) const { return std::int64_t(std::floor(v * inv_)); }
  static std::uint64_t key(std::int64_t x, std::int64_t y) {
    return (std::uint64_t(std::uint32_t(std::int32_t(x))) << 32) | std::uint32_t(std::int32_t(y));
  }
  double inv_;
  std::unordered_map<std::uint64_t, std::uint32_t> frames_;
};

/// Distance of each `from` point to the surface of `to`: signed along the nearest point's normal
/// (outside positive) and no longer than the distance to that point (at edges the tangent
/// plane is a poor model); NaN where `to` has no point within max_distance or does not cover.
struct Distances {
  std::vector<double> d;          ///< per `from` point
  std::vector<double> inv_n;      ///< 1/n_from + 1/n_to, per `from` point
  std::vector<float> spread_from, spread_to;   ///< the two voxels' own spreads (0: unknown)
  std::vector<std::uint32_t> n_from, n_to;
};
Distances distancesTo(const std::vector<MapPoint>& from, std::uint32_t min_from, const PointMap& to,
                      const Coverage& to_coverage, double max_distance, const PlaceFrames& from_frames,
                      const PlaceFrames& to_frames, std::uint32_t min_frames) {
  Distances out;
  out.d.assign(from.size(), std::nan(""));
  out.inv_n.assign(from.size(), 0.0);
  out.spread_from.assign(from.size(), 0.f);
  out.spread_to.assign(from.size(), 0.f);
  out.n_from.assign(from.size(), 1);
  out.n_to.assign(from.size(), 1);
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, from.size(), 1024), [&](const tbb::blocked_range<std::size_t>& r) {
    for (std::size_t i = r.begin(); i < r.end(); ++i) {
      if (from[i].observations < min_from) continue;
      const Eigen::Vector3d p = from[i].position.cast<double>();
      if (!from_frames.enough(p, min_frames) || !to_frames.enough(p, min_frames)) continue;
      std::size_t q;
      double d2;
      if (!to.nearest(p, max_distance, &q, &d2) || !to_coverage.covers(p)) continue;
      const double along = to.normal(q).dot(p - to.point(q));
      out.d[i] = std::copysign(std::min(std::sqrt(d2), std::abs(along)), along);
      const MapPoint& t = to.points()[q];
      out.inv_n[i] = 1.0 / from[i].observations + 1.0 / std::max<std::uint32_t>(1, t.observations);
      out.spread_from[i] = from[i].spread_m, out.spread_to[i] = t.spread_m;
      out.n_from[i] = std::max<std::uint32_t>(1, from[i].observations), out.n_to[i] = std::max<std::uint32_t>(1, t.observations);
    }
  });
  return out;
}

/// Single-linkage clusters of points (a hash grid of the link size, 27 neighbouring cells).
std::vector<std::vector<int>> clusters(const std::vector<Eigen::Vector3d>& p, double link) {
  const int n = int(p.size());
  DisjointSets sets(n);
  const double inv = 1.0 / link;
  auto key = [&](const Eigen::Vector3d& x, int dx, int dy, int dz) {
    auto k = [&](double v, int o) { return std::uint64_t(std::int64_t(std::floor(v * inv)) + o + (1 << 20)) & 0x1FFFFF; };
    return (k(x.x(), dx) << 42) | (k(x.y(), dy) << 21) | k(x.z(), dz);
  };
  std::unordered_map<std::uint64_t, std::vector<int>> grid;
  for (int i = 0; i < n; ++i) grid[key(p[i], 0, 0, 0)].push_back(i);
  for (int i = 0; i < n; ++i)
    for (int dx = -1; dx <= 1; ++dx)
      for (int dy = -1; dy <= 1; ++dy)
        for (int dz = -1; dz <= 1; ++dz) {
          const auto it = grid.find(key(p[i], dx, dy, dz));
          if (it == grid.end()) continue;
          for (int j : it->second)
            if (j > i && (p[i] - p[j]).squaredNorm() <= link * link) sets.unite(i, j);
        }
  std::vector<std::vector<int>> out;
  std::vector<int> of(n, -1);
  for (int i = 0; i < n; ++i) {
    const int root = sets.find(i);
    if (of[root] < 0) of[root] = int(out.size()), out.emplace_back();
    out[of[root]].push_back(i);
  }
  return out;
}

/// Detections (clusters of p) whose points come within `link` of each other horizontally and
/// that together are no wider than `max_extent` in (x, y) join: pieces of one object (a spike's
/// head seen in few frames splits where its middle is seen too rarely). Deterministic: the
/// first pair in order joins first.
std::vector<std::vector<int>> mergeFragments(const std::vector<Eigen::Vector3d>& p, std::vector<std::vector<int>> groups,
                                             double link, double max_extent) {
  if (!(link > 0)) return groups;
  struct Box {
    Eigen::Vector2d lo = Eigen::Vector2d::Constant(1e300), hi = Eigen::Vector2d::Constant(-1e300);
  };
  std::vector<Box> boxes(groups.size());
  for (std::size_t g = 0; g < groups.size(); ++g)
    for (int i : groups[g]) boxes[g].lo = boxes[g].lo.cwiseMin(p[i].head<2>()), boxes[g].hi = boxes[g].hi.cwiseMax(p[i].head<2>());
  auto near = [&](std::size_t a, std::size_t b) {
    const Eigen::Vector2d lo = boxes[a].lo.cwiseMin(boxes[b].lo), hi = boxes[a].hi.cwiseMax(boxes[b].hi);
    if ((hi - lo).maxCoeff() > max_extent) return false;
    const Eigen::Vector2d gap = (boxes[a].lo - boxes[b].hi).cwiseMax(boxes[b].lo - boxes[a].hi).cwiseMax(0.0);
    if (gap.norm() > link) return false;
    for (int i : groups[a])
      for (int j : groups[b])
        if ((p[i].head<2>() - p[j].head<2>()).squaredNorm() <= link * link) return true;
    return false;
  };
  for (bool merged = true; merged;) {
    merged = false;
    for (std::size_t a = 0; a < groups.size() && !merged; ++a)
      for (std::size_t b = a + 1; b < groups.size() && !merged; ++b)
        if (near(a, b)) {
          groups[a].insert(groups[a].end(), groups[b].begin(), groups[b].end());
          boxes[a].lo = boxes[a].lo.cwiseMin(boxes[b].lo), boxes[a].hi = boxes[a].hi.cwiseMax(boxes[b].hi);
          groups.erase(groups.begin() + b), boxes.erase(boxes.begin() + b);
          merged = true;
        }
  }
  return groups;
}

/// Whether `p` lies in the field of view and range of the camera at `vp`.
bool inView(const ChangeViewpoint& vp, const Eigen::Vector3d& p) {
  const Eigen::Vector3d q = vp.R_map_cam.transpose() * (p - vp.origin);
  return q.z() >= vp.min_range_m && q.z() <= vp.max_range_m && std::abs(q.x()) <= vp.tan_half_x * q.z() &&
         std::abs(q.y()) <= vp.tan_half_y * q.z();
}

/// The `viewpoints` that may have one of `members` in view: those within their reach (the far
/// corner of the field of view at the maximum range) of the members' bounding sphere. The
/// others have none in view, so a run's thousands of viewpoints cost a cluster only a distance
/// each.
std::vector<const ChangeViewpoint*> viewpointsNear(const std::vector<Eigen::Vector3f>& members,
                                                   const std::vector<ChangeViewpoint>& viewpoints) {
  std::vector<const ChangeViewpoint*> near;
  if (members.empty()) return near;
  Eigen::Vector3d lo = members[0].cast<double>(), hi = lo;
  for (const Eigen::Vector3f& m : members) lo = lo.cwiseMin(m.cast<double>()), hi = hi.cwiseMax(m.cast<double>());
  const Eigen::Vector3d centre = 0.5 * (lo + hi);
  const double radius = 0.5 * (hi - lo).norm();
  for (const ChangeViewpoint& vp : viewpoints) {
    const double reach = vp.max_range_m * std::sqrt(1.0 + vp.tan_half_x * vp.tan_half_x + vp.tan_half_y * vp.tan_half_y);
    if ((centre - vp.origin).norm() <= reach + radius + 1e-6) near.push_back(&vp);
  }
  return near;
}

/// The mean over `members` of the number of `viewpoints` that have each in view.
double meanViews(const std::vector<Eigen::Vector3f>& members, const std::vector<ChangeViewpoint>& viewpoints) {
  const std::vector<const ChangeViewpoint*> near = viewpointsNear(members, viewpoints);
  std::size_t views = 0;
  for (const Eigen::Vector3f& m : members)
    for (const ChangeViewpoint* vp : near) views += inView(*vp, m.cast<double>());
  return members.empty() ? 0.0 : double(views) / double(members.size());
}

/// The fraction of the rays from `viewpoints` through (up to 40 of) `members` that meet the
/// map behind them: within `radius` of the ray, from 4 mm to `depth` beyond the point. -1: no
/// viewpoint saw them.
double backedFraction(const std::vector<Eigen::Vector3f>& members, const PointMap& map,
                      const std::vector<ChangeViewpoint>& viewpoints, double depth, double radius) {
  const std::size_t step = std::max<std::size_t>(1, members.size() / 40);
  const std::vector<const ChangeViewpoint*> near = viewpointsNear(members, viewpoints);
  std::size_t rays = 0, backed = 0;
  std::size_t index;
  double d2;
  for (std::size_t m = 0; m < members.size(); m += step) {
    const Eigen::Vector3d p = members[m].cast<double>();
    for (const ChangeViewpoint* vp_near : near) {
      const ChangeViewpoint& vp = *vp_near;
      if (!inView(vp, p)) continue;
      const Eigen::Vector3d ray = (p - vp.origin).normalized();
      ++rays;
      for (double t = 0.004; t <= depth; t += 0.002)
        if (map.nearest(p + t * ray, radius, &index, &d2)) {
          ++backed;
          break;
        }
    }
  }
  return rays == 0 ? -1.0 : double(backed) / double(rays);
}

/// Whether the voxel `p` of `cloud` (its points `observations`) is the noise's tail of a
/// surface voxel of the same cloud just below it (LodChangeOptions::tail_ratio).
bool noiseTail(const Eigen::Vector3d& p, std::uint32_t observations, const PointMap& cloud, const LodChangeOptions& o,
               std::vector<std::size_t>* scratch) {
  const double lo = 0.4 * o.voxel_m, hi = 1.6 * o.voxel_m, across = 0.7 * o.voxel_m;
  cloud.within(p, std::hypot(across, hi), scratch);
  for (std::size_t j : *scratch) {
    const Eigen::Vector3d q = cloud.point(j);
    const double below = p.z() - q.z();
    if (below < lo || below > hi || (p - q).head<2>().norm() > across) continue;
    if (o.tail_ratio * double(cloud.points()[j].observations) >= double(std::max<std::uint32_t>(1, observations)))
      return true;
  }
  return false;
}

double robustSpread(std::vector<double> v) {  // 1.4826 x median absolute value
  if (v.empty()) return 0.0;
  for (double& x : v) x = std::abs(x);
  std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
  return 1.4826 * v[v.size() / 2];
}

}  // namespace

std::vector<Detection> detectChangesLod(const std::vector<MapPoint>& new_run, const PointMap& prior,
                                        const LodChangeOptions& o, LodChangeStats* stats,
                                        const std::vector<ChangeViewpoint>& viewpoints) {
  std::string error;
  if (!o.IsValid(&error)) throw std::invalid_argument("change detection: " + error);
  LodChangeStats st;
  std::vector<Detection> detections;
  if (new_run.empty() || prior.size() == 0) {
    if (stats) *stats = st;
    return detections;
  }
  const std::uint32_t min_new = minObservations(new_run, o), min_map = minObservations(prior.points(), o);
  const PointMap fresh(new_run);
  const Coverage map_coverage(new_run, prior.points(), o.coverage_cell_m, o.coverage_margin_cells,
                              o.coverage_min_fraction);
  const Coverage new_coverage(prior.points(), new_run, o.coverage_cell_m, o.coverage_margin_cells,
                              o.coverage_min_fraction);
  const PlaceFrames new_frames(new_run, o.coverage_cell_m), map_frames(prior.points(), o.coverage_cell_m);
  const Distances added =
      distancesTo(new_run, min_new, prior, map_coverage, o.max_distance_m, new_frames, map_frames, o.min_frames);
  const Distances gone =
      distancesTo(prior.points(), min_map, fresh, new_coverage, o.max_distance_m, map_frames, new_frames, o.min_frames);

  // One measurement's noise from the run itself: the spread of the distances over both
  // directions is s0 sqrt(mean(1/n_new + 1/n_map)).
  {
    std::vector<double> all;
    double inv_sum = 0;
    for (const Distances* ds : {&added, &gone})
      for (std::size_t i = 0; i < ds->d.size(); ++i)
        if (!std::isnan(ds->d[i])) all.push_back(ds->d[i]), inv_sum += ds->inv_n[i];
    st.compared_new = std::count_if(added.d.begin(), added.d.end(), [](double v) { return !std::isnan(v); });
    st.compared_map = all.size() - st.compared_new;
    st.distance_spread_m = robustSpread(all);
    st.noise_m = all.empty() ? 0.0 : st.distance_spread_m / std::sqrt(inv_sum / double(all.size()));
    if (o.fallback_noise_m > 0 && all.size() < o.min_calibration_distances) st.noise_m = o.fallback_noise_m;
  }
  // Each voxel's own spread where it has one (flying pixels at an edge widen it), never less
  // than half the calibrated noise; Lague et al. 2013, eq. 1.
  auto lod = [&](const Distances& ds, std::size_t i) {
    auto sigma = [&](float spread, std::uint32_t n) {
      return std::max(n >= 2 && spread > 0 ? double(spread) : st.noise_m, 0.5 * st.noise_m);
    };
    const double a = sigma(ds.spread_from[i], ds.n_from[i]), b = sigma(ds.spread_to[i], ds.n_to[i]);
    return std::max(o.min_change_m,
                    o.confidence_z * (std::sqrt(a * a / ds.n_from[i] + b * b / ds.n_to[i]) + o.registration_sigma_m));
  };
  {
    std::vector<double> lods;
    for (std::size_t i = 0; i < added.d.size(); ++i)
      if (!std::isnan(added.d[i])) lods.push_back(lod(added, i));
    if (!lods.empty()) {
      std::nth_element(lods.begin(), lods.begin() + lods.size() / 2, lods.end());
      st.median_lod_m = lods[lods.size() / 2];
    }
  }

  // Beyond the LoD, outside the other surface: material added (new run) or gone (map).
  for (int sign : {+1, -1}) {
    const Distances& ds = sign > 0 ? added : gone;
    const std::vector<MapPoint>& pts = sign > 0 ? new_run : prior.points();
    std::vector<Eigen::Vector3d> p;
    std::vector<int> index;
    for (std::size_t i = 0; i < ds.d.size(); ++i)
      if (!std::isnan(ds.d[i]) && ds.d[i] > lod(ds, i)) p.push_back(pts[i].position.cast<double>()), index.push_back(int(i));
    (sign > 0 ? st.raised_points : st.missing_points) = p.size();
    std::vector<std::vector<int>> groups;
    for (auto& members : clusters(p, o.cluster_link_m))
      if (int(members.size()) >= o.min_cluster_points) groups.push_back(std::move(members));
    for (const auto& members : mergeFragments(p, std::move(groups), o.fragment_link_m, o.spike_max_extent_m)) {
      double height = 0;
      for (int m : members) height = std::max(height, ds.d[index[m]]);
      if (sign < 0 && height < o.min_missing_height_m) continue;
      if (o.max_tail_fraction > 0 && o.tail_ratio > 0) {
        const PointMap& own = sign > 0 ? fresh : prior;
        std::vector<std::size_t> scratch;
        std::size_t tails = 0;
        for (int m : members) tails += noiseTail(p[m], pts[index[m]].observations, own, o, &scratch);
        if (double(tails) > o.max_tail_fraction * double(members.size())) {
          ++st.noise_tails;
          continue;
        }
      }
      if (sign < 0 && o.min_missing_frames > 1) {
        // Material gone: the survey must have seen most of it in enough frames of its own (the
        // median voxel; maps that do not count frames are not tested).
        std::vector<std::uint32_t> frames;
        for (int m : members)
          if (pts[index[m]].frames > 0) frames.push_back(pts[index[m]].frames);
        if (!frames.empty()) {
          std::nth_element(frames.begin(), frames.begin() + frames.size() / 2, frames.end());
          if (frames[frames.size() / 2] < o.min_missing_frames) {
            ++st.seen_once;
            continue;
          }
        }
      }
      Detection d;
      Eigen::Vector3d lo = Eigen::Vector3d::Constant(1e300), hi = -lo, sum = Eigen::Vector3d::Zero(), rgb = Eigen::Vector3d::Zero();
      int colored = 0;
      for (int m : members) {
        const MapPoint& mp = pts[index[m]];
        sum += p[m];
        lo = lo.cwiseMin(p[m]), hi = hi.cwiseMax(p[m]);
        if (mp.rgb[0] || mp.rgb[1] || mp.rgb[2]) rgb += Eigen::Vector3d(mp.rgb[0], mp.rgb[1], mp.rgb[2]), ++colored;
      }
      d.position = sum / double(members.size());
      d.extent = hi - lo;
      d.points = int(members.size());
      for (int m : members) d.members.push_back(p[m].cast<float>());
      d.height_m = sign * height;
      if (sign > 0 && o.min_backed_fraction > 0 && !viewpoints.empty()) {
        // Material added: the map behind it (the survey saw past the place). Not for material
        // gone: a part gone can leave a hole (a bolt's), with nothing behind it to see.
        const double backed = backedFraction(d.members, prior, viewpoints, o.backing_depth_m, o.backing_radius_m);
        if (backed >= 0 && backed < o.min_backed_fraction) {
          ++st.unbacked;
          continue;
        }
      }
      if (sign < 0 && o.min_missing_views > 0 && !viewpoints.empty() &&
          meanViews(d.members, viewpoints) < o.min_missing_views) {
        ++st.unviewed;
        continue;
      }
      if (sign > 0) {
        if (colored > 0) rgb /= colored;
        const bool green = colored > 0 && rgb.y() > 1.15 * rgb.x() && rgb.y() > 1.15 * rgb.z();
        d.type = green ? "vegetation" : d.extent.head<2>().maxCoeff() <= o.spike_max_extent_m ? "raised_spike" : "foreign_object";
      } else {
        d.type = "missing_spike";  // or a bolt: by its height, below
      }
      detections.push_back(d);
    }
  }
  // A part that moved (a spike pulled up) leaves its old place empty: material gone where
  // material was added is the same change, not a second one.
  {
    std::vector<Detection> kept;
    for (const auto& d : detections) {
      bool displaced = false;
      if (d.height_m < 0)
        for (const auto& r : detections)
          if (r.height_m > 0 && (r.position - d.position).head<2>().norm() <= o.displacement_link_m) displaced = true;
      if (!displaced) kept.push_back(d);
    }
    detections.swap(kept);
  }
  // Where a change sits between the lowest and the highest map surface around: raised material
  // on the highest (the railhead) is an object, whatever its size; material gone from half way
  // up (the rail's web) is a joint bolt, from low down (the tie plate) a spike's head.
  for (auto& d : detections) {
    std::vector<std::size_t> near;
    prior.within(d.position, o.top_surface_radius_m, &near);
    if (near.empty()) continue;
    double top = -1e300, bottom = 1e300;
    for (std::size_t i : near) top = std::max(top, prior.point(i).z()), bottom = std::min(bottom, prior.point(i).z());
    if (d.type == "raised_spike" && d.position.z() - d.height_m >= top - o.top_surface_tolerance_m)
      d.type = "foreign_object";
    if (d.height_m < 0 && top > bottom)
      d.type = (d.position.z() - bottom) / (top - bottom) > 0.55 ? "missing_bolt" : "missing_spike";
  }
  std::sort(detections.begin(), detections.end(), [](const Detection& a, const Detection& b) {
    return a.position.x() != b.position.x() ? a.position.x() < b.position.x() : a.position.y() < b.position.y();
  });
  if (stats) *stats = st;
  return detections;
}

}  // namespace scanbench
