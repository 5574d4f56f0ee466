#pragma once
/// Longitudinal road profiles from a run's map (thesis, sec. 6.x): a reference plane
/// z = a + b x + c y fitted to the map and subtracted, the elevation sampled along each wheel
/// path (the ground under each down-looking camera), and the International Roughness Index of
/// each profile, overall and per segment.
#include <Eigen/Core>
#include <string>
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
