#pragma once
/// Road distresses from a run's map alone (no prior needed: the survey's road has them too):
/// the map rasterised into a height grid over the reference plane, a local reference surface
/// taken out (a median of block medians, wider than any pothole, refined by a Gaussian mean of
/// the cells near it), and the cells sunk below it or raised above it clustered into potholes,
/// cracks and loose gravel with size and depth.
#include <Eigen/Core>
#include <string>
#include <vector>

#include "core/ChangeDetector.hpp"
#include "core/PointMap.hpp"

namespace scanbench {

struct RoadDistressOptions {
  double cell_m = 0.005;              ///< height grid cell (the map's voxel)
  /// Cells whose points were averaged from fewer than this fraction of the median cell's
  /// observations are left out.
  double min_observation_fraction = 0.3;
  double block_m = 0.25;              ///< reference surface: medians of blocks this size ...
  int reference_blocks = 3;           ///< ... then the median of the blocks within this many,
  double smoothing_m = 0.04;          ///< refined: a Gaussian of this sigma over the cells near it
  double min_depth_m = 0.006;         ///< a cell this far below the reference is sunk
  double min_raise_m = 0.005;         ///< ... this far above it, raised
  double link_m = 0.015;              ///< sunk cells closer than this join one distress
  int min_cells = 12;                 ///< a distress has at least this many cells ...
  int min_piece_cells = 3;            ///< ... a crack's pieces at least this many each
  double pothole_min_area_m2 = 0.005; ///< smaller sunk clusters are cracks or nothing
  double pothole_min_fill = 0.3;      ///< sunk area over the cluster's oriented box
  double pothole_max_elongation = 4.0;
  double crack_link_m = 0.3;          ///< crack pieces closer than this are one crack
  double crack_min_length_m = 0.15;
  double alligator_min_width_m = 0.2; ///< a crack this wide across its axis, sparse, is a network
  double stone_link_m = 0.15;         ///< raised bumps this close are one gravel patch ...
  int gravel_min_stones = 15;         ///< ... of at least this many stones
  bool IsValid(std::string* error) const;
};

struct RoadDistressStats {
  std::size_t cells = 0;              ///< height grid cells with map points
  std::size_t sunk_cells = 0, raised_cells = 0;
  double residual_rms_m = 0.0;        ///< of the cells against the reference surface
};

/// Detections (type pothole, crack with kind longitudinal / transverse / diagonal / alligator, or
/// loose_gravel) in the map frame, whose x is along the road. `plane` = (a, b, c) of the map's
/// reference plane z = a + b x + c y (RoadProfiles::plane). Deterministic.
std::vector<Detection> detectRoadDistress(const std::vector<MapPoint>& map, const Eigen::Vector3d& plane,
                                          const RoadDistressOptions& options, RoadDistressStats* stats = nullptr);

}  // namespace scanbench
