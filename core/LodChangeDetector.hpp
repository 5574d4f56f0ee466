#pragma once
/// Change detection against a level of detection (in the spirit of M3C2's LoD95, Lague et al.
/// 2013): every well-observed voxel of the new run gets its signed distance to the prior map's
/// surface (along the nearest map point's normal, never more than the distance to that point),
/// and every voxel of the map its distance to the new run's surface. A distance is a change only
/// where it exceeds LoD = z (sqrt(s_new^2/n_new + s_map^2/n_map) + reg) (M3C2's LoD95): s each
/// voxel's own spread along its normal, never below half of s0, one measurement's noise
/// calibrated from the run itself (the robust spread of all distances, most of which are
/// unchanged surface; it also stands in where a voxel has no spread); n the points each voxel
/// averaged; reg the localisation error. Material added shows in the first direction, material
/// gone in the second.
#include <Eigen/Core>
#include <string>
#include <vector>

#include "core/ChangeDetector.hpp"
#include "core/PointMap.hpp"

namespace scanbench {

struct LodChangeOptions {
  double max_distance_m = 0.15;          ///< farther off: the other cloud did not see the place
  double registration_sigma_m = 0.001;   ///< the run's localisation error in the map
  double confidence_z = 1.96;            ///< LoD95
  double min_change_m = 0.003;           ///< never smaller, whatever the LoD
  /// Voxels averaged from fewer than this fraction of their cloud's median points (and never
  /// fewer than min_observations) are not compared: seen in too few frames.
  double min_observation_fraction = 0.25;
  std::uint32_t min_observations = 2;
  /// Where fewer frames of either run saw a voxel's place (the most frames any voxel counted in
  /// its coverage cell and the 8 around; each camera's frame one; maps without the count: not
  /// filtered), it is not compared: one view's mixed pixels and motion artifacts are not averaged out, and
  /// where the runs overlap little much of the track is seen by one frame only.
  std::uint32_t min_frames = 2;
  /// Material gone counts only where the prior map's voxels of it (their median) were seen by
  /// at least this many frames (0 or 1, or maps without the count: not tested). One survey
  /// frame's motion artifacts at depth edges (phantom surfaces a later view sees through) are
  /// not evidence that anything was there.
  std::uint32_t min_missing_frames = 2;
  /// Compared a batch at a time (MapBatcher), a batch with fewer distances than this keeps
  /// `fallback_noise_m` (the batch before's) as its s0 rather than calibrate its own (0: always
  /// calibrate).
  std::size_t min_calibration_distances = 20000;
  double fallback_noise_m = 0.0;
  double coverage_cell_m = 0.02;         ///< a change counts only where the other cloud covers
  int coverage_margin_cells = 2;         ///< ... its (x, y) cell, and within this many cells
  double coverage_min_fraction = 0.95;   ///< ... the cells of this fraction of this cloud's points
  /// A voxel is the noise's tail of a surface just below it when a voxel of its own cloud 0.4
  /// to 1.6 voxels lower and within 0.7 of a voxel horizontally (its column's, or the next
  /// column's centroid) averaged 1 / tail_ratio times its points or more: a surface seen in
  /// many frames straddles voxel layers, and the few points that scatter into the layer above
  /// make voxels of their own, a few millimetres up.
  /// A detection of more than max_tail_fraction such voxels is no change (0: not tested).
  /// Measured on the 100 m rail preset's inspection: the five false 4-5 mm raised spikes 0.75-1
  /// such voxels, the nine true spikes 0-0.09, material gone beside them 0-0.22.
  double tail_ratio = 0.25;
  double max_tail_fraction = 0.5;
  double voxel_m = 0.005;                ///< the maps' voxel size
  double cluster_link_m = 0.012;         ///< changed voxels this close join one detection
  int min_cluster_points = 8;
  /// Detections whose points come this near horizontally, and no wider together than a spike,
  /// are pieces of one object and join (0: never).
  double fragment_link_m = 0.02;
  /// Material gone must be at least this deep: where the other run saw a surface from a
  /// slightly different place, a thin sliver of the map can look gone (occlusion), a part not.
  double min_missing_height_m = 0.006;
  double spike_max_extent_m = 0.08;      ///< raised and no wider: a spike; wider: an object
  double displacement_link_m = 0.04;     ///< material gone this near material added: one change
  /// Raised material whose base is within the tolerance of the highest map surface within the
  /// radius (the railhead) is an object on it, not a spike.
  double top_surface_radius_m = 0.3;
  double top_surface_tolerance_m = 0.02;
  /// Material added counts only where the rays from the inspection's cameras that see it meet
  /// the map's surface behind it, in at least this fraction of those rays: the survey saw past
  /// the place, so it was empty then. Where the map has nothing behind, the survey's view was
  /// blocked (the rail's or a stone's occlusion shadow, seen from elsewhere now) and nothing is
  /// known. Measured on the sweeps' rail: true spikes 0.91-1.00, false changes at 1-2 m/s
  /// 0-0.77. Material gone is not tested (a part gone can leave a hole, a bolt's, with nothing
  /// behind it). 0, or no viewpoints given: not tested.
  double min_backed_fraction = 0.8;
  double backing_depth_m = 0.10;         ///< how far behind the change the map is looked for
  double backing_radius_m = 0.003;       ///< ... within this distance of the ray
  /// Material gone counts only where the inspection's camera frames that had its voxels in view
  /// number this many or more, on average over the voxels: its absence from the new run's map
  /// is evidence only where the new run looked. At the edge of the inspection's coverage (the
  /// survey began further back) a spike's side seen by 2 survey frames lay in view of 3.2
  /// inspection frames and is in no inspection frame's map; gone parts in the middle of a run
  /// at 0.1 m/s and 2 FPS lie in view of 18-19. 0, or no viewpoints given: not tested.
  double min_missing_views = 4.0;
  bool IsValid(std::string* error) const;
};

/// A camera of the inspection run, for the backing test: where it was, its axes in the map (z
/// forward) and the tangents of its half fields of view.
struct ChangeViewpoint {
  Eigen::Vector3d origin = Eigen::Vector3d::Zero();
  Eigen::Matrix3d R_map_cam = Eigen::Matrix3d::Identity();
  double tan_half_x = 0.7, tan_half_y = 0.58;
  double min_range_m = 0.3, max_range_m = 4.5;
};

struct LodChangeStats {
  std::size_t compared_new = 0, compared_map = 0;  ///< voxels with a distance
  double noise_m = 0.0;                  ///< s0: one measurement's calibrated noise
  double distance_spread_m = 0.0;        ///< robust std of the distances, both directions
  double median_lod_m = 0.0;
  std::size_t raised_points = 0, missing_points = 0;  ///< beyond the LoD
  std::size_t unbacked = 0;              ///< material added dropped: the map not behind it (min_backed_fraction)
  std::size_t seen_once = 0;             ///< material gone dropped: too few survey frames saw it (min_missing_frames)
  std::size_t unviewed = 0;              ///< material gone dropped: in view of too few inspection frames (min_missing_views)
  std::size_t noise_tails = 0;           ///< detections dropped: the noise's tail of a surface below (max_tail_fraction)
};

/// Detections in map coordinates; height_m is signed (material gone: negative). Types from
/// sign, size, place and color: raised_spike, foreign_object (wide, or on the highest surface:
/// the railhead), vegetation (green); missing_spike (gone from low down: the tie plate),
/// missing_bolt (from half way up: the rail's web). Deterministic.
std::vector<Detection> detectChangesLod(const std::vector<MapPoint>& new_run, const PointMap& prior,
                                        const LodChangeOptions& options, LodChangeStats* stats = nullptr,
                                        const std::vector<ChangeViewpoint>& viewpoints = {});

}  // namespace scanbench
