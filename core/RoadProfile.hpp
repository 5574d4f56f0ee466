#pragma once
/// Longitudinal road profiles from a run's map (thesis, sec. 6.x): a reference plane
/// z = a + b x + c y fitted to the map and subtracted, the elevation sampled along each wheel
/// path (the ground under each down-looking camera), and the International Roughness Index of
/// each profile, overall and per segment.
#include <Eigen/Core>
#include <cstdint>
#include <string>
#include <unordered_map>
#include <utility>
#include <vector>

#include "core/PointMap.hpp"
#include "core/Pose.hpp"
#include "core/Roughness.hpp"

namespace scanbench {

struct RoadProfileOptions {
  double sample_m = 0.01;            ///< profile spacing along the path
  double band_half_width_m = 0.02;   ///< map points this close to a wheel path's line count
  int min_points = 3;                ///< a sample needs this many points (else interpolated)
  double segment_m = 10.0;           ///< IRI per segment of this length
  /// Built as the map comes (RoadProfileBuilder): the points within this of a camera's track
  /// are kept. More than the band and the most a camera strays from its wheel path.
  double keep_m = 0.08;
  IriOptions iri;
  bool IsValid(std::string* error) const;
};

/// One wheel path's profile, sampled at the stations of RoadProfiles.
struct WheelPathProfile {
  std::string camera;                ///< the camera over this wheel path
  double lateral_m = 0.0;            ///< offset from the rig's centre path (left positive)
  std::vector<double> z_m;           ///< elevation above the reference plane, per station
  double coverage = 0.0;             ///< fraction of stations measured (others interpolated)
  double iri_m_per_km = 0.0;
  std::vector<double> segment_iri_m_per_km;  ///< full segments from the first station
};

struct RoadProfiles {
  Eigen::Vector3d plane = Eigen::Vector3d::Zero();  ///< (a, b, c): z = a + b x + c y, map frame
  double station0_m = 0.0;           ///< station of the first sample: distance along the rig's
                                     ///< centre path from its first frame
  double sample_m = 0.0;
  std::vector<Eigen::Vector3d> centre_map;  ///< the centre path's point (on the plane) per station
  std::vector<WheelPathProfile> paths;      ///< left first (largest lateral offset)
  double max_track_offset_m = 0.0;          ///< the farthest a camera strayed from its wheel path
};

/// Least-squares plane z = a + b x + c y through points given one at a time (about the first,
/// for conditioning).
struct PlaneSums {
  void add(const Eigen::Vector3f& p);
  Eigen::Vector3d plane() const;  ///< (a, b, c)
  Eigen::Vector3d origin = Eigen::Vector3d::Zero();
  Eigen::Matrix3d A = Eigen::Matrix3d::Zero();  ///< of the rows (1, x, y)
  Eigen::Vector3d b = Eigen::Vector3d::Zero();
  std::size_t n = 0;
};

/// Least-squares plane z = a + b x + c y through the map's points: (a, b, c).
Eigen::Vector3d fitReferencePlane(const std::vector<MapPoint>& map);

/// The profiles of a map that comes a part at a time (a long run's map is never held whole):
/// the reference plane's sums take every point; of the points only those within keep_m in
/// (x, y) of a camera's track are kept (12 bytes each), which the wheel paths are sampled from
/// in the end. Camera positions come before the points their frames saw.
class RoadProfileBuilder {
 public:
  explicit RoadProfileBuilder(const RoadProfileOptions& options);
  void addCameraPosition(std::size_t camera, const Eigen::Vector3d& position_map);
  void add(const std::vector<MapPoint>& points);
  /// See measureRoadProfiles. Throws InputError where a camera strays from its wheel path by
  /// more than keep_m allows (points the path takes may not have been kept).
  RoadProfiles finish(const std::vector<Trajectory>& camera_paths, const std::vector<std::string>& camera_names) const;
  std::size_t keptPoints() const { return kept_.size(); }
  std::size_t points() const { return sums_.n; }

 private:
  bool nearTrack(const Eigen::Vector2d& q) const;
  RoadProfileOptions o_;
  std::vector<std::vector<Eigen::Vector2d>> tracks_;  ///< per camera
  std::vector<std::pair<Eigen::Vector2d, Eigen::Vector2d>> ends_;  ///< per camera: its first and last direction
  std::unordered_map<std::uint64_t, std::vector<std::pair<std::uint32_t, std::uint32_t>>> grid_;  ///< (camera, segment)
  std::vector<Eigen::Vector3f> kept_;
  PlaneSums sums_;
};

/// Samples the profile under each camera's path. `camera_paths[c]` is camera c's trajectory in
/// the map frame (the map's z is up, as it is for the first cart pose); each camera must look
/// down at its wheel path. Throws InputError if the map or the paths are too short for a profile.
RoadProfiles measureRoadProfiles(const std::vector<MapPoint>& map, const std::vector<Trajectory>& camera_paths,
                                 const std::vector<std::string>& camera_names, const RoadProfileOptions& options);

/// IRI of every full `segment_m` segment of a profile sampled every `dx_m` (segments start at
/// the first sample; a trailing partial segment is left out).
std::vector<double> segmentIri(const std::vector<double>& z_m, double dx_m, double segment_m,
                               const IriOptions& options = {});

}  // namespace scanbench
