#pragma once
/// Map-based change detection (thesis, sec. 5.3): octree cells of the new run that the prior
/// map does not hold are changes; they are verified against the map surface and clustered.
#include <Eigen/Core>
#include <string>
#include <vector>

#include "core/PointMap.hpp"

namespace scanbench {

struct ChangeDetectorOptions {
  double octree_resolution_m = 0.01;  ///< thesis octree cell size
  double min_distance_m = 0.006;      ///< a changed point lies at least this far off the map
  double max_distance_m = 0.15;       ///< beyond this the map simply did not see the place
  double coverage_cell_m = 0.02;      ///< changes count only where the map covers the ground
  int coverage_margin_cells = 2;      ///< ... in every cell within this many cells (x, y)
  /// A new-run voxel counts only if it averaged at least this fraction of the run's median
  /// points per voxel (a surface seen in few frames, such as a crevice wall at a grazing angle,
  /// is not a change); the median scales with frame spacing, so the threshold does too ...
  double min_observation_fraction = 0.25;
  std::uint32_t min_observations = 2;  ///< ... and never below this many points
  double cluster_link_m = 0.012;      ///< points closer than this join one cluster
  int min_cluster_points = 8;
  bool IsValid(std::string* error) const;
};

/// A change found by the detector, in map coordinates.
struct Detection {
  std::string type;                   ///< defect type name (shared/DESIGN.md)
  std::string kind;                   ///< subtype where the type has them (cracks)
  Eigen::Vector3d position;           ///< centroid of the changed points
  Eigen::Vector3d extent;             ///< axis-aligned size of the cluster
  double height_m = 0.0;              ///< largest distance of a changed point off the map
  double area_m2 = 0.0;               ///< road distresses: the area sunk
  int points = 0;
  /// The changed points themselves (map frame): material added lies in the new run, material
  /// gone in the prior map.
  std::vector<Eigen::Vector3f> members;
};

struct ChangeDetectorStats {
  std::uint32_t median_observations = 0;
  std::uint32_t min_observations_used = 0;
  std::size_t new_voxel_points = 0;   ///< octree: in cells the map lacks
  std::size_t changed_points = 0;     ///< after verification against the map surface
};

/// Compares the voxelised new run with the prior map.
std::vector<Detection> detectChanges(const std::vector<MapPoint>& new_run, const PointMap& prior,
                                     const ChangeDetectorOptions& options,
                                     ChangeDetectorStats* stats = nullptr);

}  // namespace scanbench
