#include "core/ChangeDetector.hpp"

#include <pcl/octree/octree_pointcloud_changedetector.h>
#include <pcl/point_types.h>

#include <algorithm>
#include <cmath>
#include <numeric>
#include <unordered_map>
#include <unordered_set>

#include "core/DisjointSets.hpp"

namespace scanbench {

bool ChangeDetectorOptions::IsValid(std::string* error) const {
  if (!(octree_resolution_m > 0 && min_distance_m > 0 && max_distance_m > min_distance_m &&
        cluster_link_m > 0 && min_cluster_points >= 1 && coverage_cell_m > 0 &&
        coverage_margin_cells >= 0 && min_observation_fraction >= 0 && min_observation_fraction <= 1)) {
    if (error) *error = "resolutions and distances must be positive, max_distance > min_distance";
    return false;
  }
  return true;
}

namespace {

pcl::PointCloud<pcl::PointXYZ>::Ptr toPcl(const std::vector<MapPoint>& points) {
  auto cloud = std::make_shared<pcl::PointCloud<pcl::PointXYZ>>();
  cloud->reserve(points.size());
  for (const auto& p : points) cloud->push_back({p.position.x(), p.position.y(), p.position.z()});
  return cloud;
}

}  // namespace

std::vector<Detection> detectChanges(const std::vector<MapPoint>& new_run, const PointMap& prior,
                                     const ChangeDetectorOptions& options,
                                     ChangeDetectorStats* stats) {
  ChangeDetectorStats local;
  ChangeDetectorStats& st = stats ? *stats : local;
  {
    std::vector<std::uint32_t> counts;
    counts.reserve(new_run.size());
    for (const auto& m : new_run) counts.push_back(m.observations);
    if (!counts.empty()) {
      std::nth_element(counts.begin(), counts.begin() + counts.size() / 2, counts.end());
      st.median_observations = counts[counts.size() / 2];
    }
    st.min_observations_used = std::max(
        options.min_observations,
        static_cast<std::uint32_t>(std::lround(options.min_observation_fraction * st.median_observations)));
  }
  // 1. Octree change detection as in the thesis: voxels of the new run absent from the map.
  pcl::octree::OctreePointCloudChangeDetector<pcl::PointXYZ> octree(options.octree_resolution_m);
  octree.setInputCloud(toPcl(prior.points()));
  octree.addPointsFromInputCloud();
  octree.switchBuffers();
  octree.setInputCloud(toPcl(new_run));
  octree.addPointsFromInputCloud();
  std::vector<int> new_voxel_points;
  octree.getPointIndicesFromNewVoxels(new_voxel_points);
  std::sort(new_voxel_points.begin(), new_voxel_points.end());

  // Where the prior map saw the ground: cells of the (x, y) plane of the map frame.
  const double inv_cov = 1.0 / options.coverage_cell_m;
  auto cov_key = [&](double x, double y) {
    return (std::uint64_t(std::uint32_t(std::int32_t(std::floor(x * inv_cov)))) << 32) |
           std::uint32_t(std::int32_t(std::floor(y * inv_cov)));
  };
  std::unordered_set<std::uint64_t> covered;
  for (const auto& m : prior.points()) covered.insert(cov_key(m.position.x(), m.position.y()));
  auto inside_coverage = [&](const Eigen::Vector3d& p) {
    const int r = options.coverage_margin_cells;
    for (int dx = -r; dx <= r; ++dx)
      for (int dy = -r; dy <= r; ++dy)
        if (!covered.count(cov_key(p.x() + dx * options.coverage_cell_m, p.y() + dy * options.coverage_cell_m)))
          return false;
    return true;
  };

  // 2. Keep points the map surface does not explain (off the map by more than the noise, but
  //    near enough that the map saw this place).
  struct Changed {
    Eigen::Vector3d p;
    double distance;
  };
  std::vector<Changed> changed;
  for (int i : new_voxel_points) {
    const MapPoint& m = new_run[i];
    if (m.observations < st.min_observations_used) continue;
    const Eigen::Vector3d p = m.position.cast<double>();
    std::size_t k;
    double d2;
    if (!prior.nearest(p, options.max_distance_m, &k, &d2)) continue;
    // Added material only (raised parts, objects): the point lies outside the map surface,
    // on the side its normal faces. Points behind it are places the prior could not see into.
    if (prior.normal(k).dot(p - prior.point(k)) <= 0) continue;
    const double d = std::sqrt(d2);
    if (d < options.min_distance_m || !inside_coverage(p)) continue;
    changed.push_back({p, d});
  }
  st.new_voxel_points = new_voxel_points.size();
  st.changed_points = changed.size();

  // 3. Cluster by single linkage: points within the link distance join, found through a hash
  //    grid of that cell size (27 neighbouring cells).
  const int n = static_cast<int>(changed.size());
  DisjointSets sets(n);
  {
    const double link = options.cluster_link_m, inv = 1.0 / link;
    auto cell = [&](const Eigen::Vector3d& p) {
      return Eigen::Vector3i(int(std::floor(p.x() * inv)), int(std::floor(p.y() * inv)),
                             int(std::floor(p.z() * inv)));
    };
    auto key = [](const Eigen::Vector3i& c) {
      return (std::uint64_t(std::uint32_t(c.x()) & 0x1FFFFF) << 42) |
             (std::uint64_t(std::uint32_t(c.y()) & 0x1FFFFF) << 21) |
             std::uint64_t(std::uint32_t(c.z()) & 0x1FFFFF);
    };
    std::unordered_map<std::uint64_t, std::vector<int>> grid;
    for (int i = 0; i < n; ++i) grid[key(cell(changed[i].p))].push_back(i);
    for (int i = 0; i < n; ++i) {
      const Eigen::Vector3i c = cell(changed[i].p);
      for (int dx = -1; dx <= 1; ++dx)
        for (int dy = -1; dy <= 1; ++dy)
          for (int dz = -1; dz <= 1; ++dz) {
            const auto it = grid.find(key(c + Eigen::Vector3i(dx, dy, dz)));
            if (it == grid.end()) continue;
            for (int j : it->second)
              if (j > i && (changed[i].p - changed[j].p).squaredNorm() <= link * link) sets.unite(i, j);
          }
    }
  }
  std::vector<std::vector<int>> clusters;
  std::vector<int> cluster_of(n, -1);
  for (int i = 0; i < n; ++i) {
    const int root = sets.find(i);
    if (cluster_of[root] < 0) {
      cluster_of[root] = static_cast<int>(clusters.size());
      clusters.emplace_back();
    }
    clusters[cluster_of[root]].push_back(i);
  }

  std::vector<Detection> detections;
  for (const auto& members : clusters) {
    if (static_cast<int>(members.size()) < options.min_cluster_points) continue;
    Detection d;
    Eigen::Vector3d lo = Eigen::Vector3d::Constant(1e300), hi = -lo, sum = Eigen::Vector3d::Zero();
    for (int i : members) {
      sum += changed[i].p;
      lo = lo.cwiseMin(changed[i].p);
      hi = hi.cwiseMax(changed[i].p);
      d.height_m = std::max(d.height_m, changed[i].distance);
    }
    d.position = sum / members.size();
    d.extent = hi - lo;
    d.points = static_cast<int>(members.size());
    for (int i : members) d.members.push_back(changed[i].p.cast<float>());
    // A small raised part of the fastening is a raised spike; anything larger is an object.
    d.type = d.extent.head<2>().maxCoeff() <= 0.08 ? "raised_spike" : "foreign_object";
    detections.push_back(d);
  }
  std::sort(detections.begin(), detections.end(), [](const Detection& a, const Detection& b) {
    return a.position.x() < b.position.x();
  });
  return detections;
}

}  // namespace scanbench
