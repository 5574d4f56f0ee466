#pragma once
/// A synthetic world: geometry with materials, and the ground truth that scores are measured
/// against.
#include <Eigen/Geometry>
#include <cstdint>
#include <string>
#include <vector>

#include "core/TriangleMesh.hpp"
#include "scenes/TrackAlignment.hpp"

namespace scanbench {

/// Surface optics used by the sensor model.
struct Material {
  std::string name;
  Eigen::Vector3f albedo_rgb{0.5f, 0.5f, 0.5f};  ///< linear reflectance in the color camera
  float nir_reflectivity = 0.5f;                  ///< at 860 nm (Kinect v2 illumination)
  float texture_contrast = 0.2f;                  ///< relative mm-scale albedo variation
  float specular = 0.0f;                          ///< mirror-like share of reflectance (polished steel)
};

/// 8-bit gamma-2.2 encoding of a linear intensity (clamped to [0, 1]), by table: the one
/// conversion the sensor's color, the top view and the exported mesh colors share.
std::uint8_t gammaEncode8(double linear);

/// One injected defect as written to truth/defects.json.
struct TrueDefect {
  int id = 0;
  std::string type;                        ///< e.g. raised_spike
  std::string kind;                        ///< sub-type where a type has several (crack)
  Eigen::Vector3d position = Eigen::Vector3d::Zero();  ///< world; for a spike: top of its head
  double height_mm = 0.0;                  ///< raise height, object height; pothole depth (< 0)
  double size_m = 0.0;                     ///< diameter (pothole), length (crack, patch)
  double width_mm = 0.0;                   ///< crack width
  int tie = -1;                            ///< tie index (fastening defects)
  int rail = -1;                           ///< 0 left (+y), 1 right (-y)
  int spike = -1;                          ///< 0 gauge side, 1 field side
};

/// Rail track geometry the vehicle needs. Lateral and vertical figures and stations are in track
/// coordinates (x = station along the centreline); `alignment` maps them to the world.
struct RailGeometry {
  TrackAlignment alignment;
  double length_m = 0.0;
  double gauge_m = 1.435;
  double head_width_m = 0.0;
  double rail_height_m = 0.0;
  double rail_top_z_m = 0.0;                 ///< top of the railhead crown
  double rail_center_y_m[2] = {0.0, 0.0};    ///< left (+y), right (-y)
  std::vector<double> joint_x_m;             ///< stations of the rail-joint gaps
  double joint_gap_m = 0.0;
  double joint_dip_m = 0.0;                  ///< railhead sag at each joint (raised cosine) ...
  double joint_dip_length_m = 0.0;           ///< ... over this length
  /// The railhead's vertical offset at `station` from the joints' sag (<= 0).
  double railDip(double station) const;
  std::vector<double> tie_x_m;               ///< stations of the tie centres
};

/// Road truth: the elevation along the two wheel paths and their roughness.
struct RoadGeometry {
  double length_m = 0.0;
  double width_m = 0.0;
  double wheel_path_y_m[2] = {0.9, -0.9};   ///< left, right
  double profile_dx_m = 0.0;
  std::vector<double> z_left_m, z_right_m;   ///< true elevation along each wheel path
  double iri_left_m_per_km = 0.0, iri_right_m_per_km = 0.0;
  std::vector<double> segment_iri_left, segment_iri_right;  ///< per 10 m segment
  std::string iso_class;
};

struct World {
  std::string type;                          ///< rail | road
  TriangleMesh mesh;
  std::vector<Material> materials;
  std::vector<TrueDefect> defects;
  RailGeometry rail;                         ///< rail worlds
  RoadGeometry road;                         ///< road worlds
};

}  // namespace scanbench
