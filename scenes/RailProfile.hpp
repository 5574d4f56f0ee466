#pragma once
/// Rail cross-sections by their published dimensions.
#include <Eigen/Core>
#include <string>
#include <vector>

namespace scanbench {

/// A closed cross-section in the (y, z) plane: y across the rail (0 = web centre), z up from
/// the base. Vertices run counter-clockwise; `is_head[i]` marks the edge i -> i+1 as part of the
/// running surface (polished railhead).
struct RailProfile {
  std::string name;
  double height_m = 0.0;
  double head_width_m = 0.0;
  double base_width_m = 0.0;
  double web_thickness_m = 0.0;
  double base_edge_thickness_m = 0.0;   ///< thickness of the base flange at its edge
  double fishing_bottom_m = 0.0;        ///< top of the base where it meets the web (z)
  double fishing_top_m = 0.0;           ///< underside of the head where it meets the web (z)
  std::vector<Eigen::Vector2d> vertices;
  std::vector<bool> is_head;
};

/// 115RE (AREMA): height 168.28 mm, head 69.06, base 139.70, web 15.88; 136RE: 185.74, 74.61,
/// 152.40, 17.46. Head crown radius 254 mm (10 in) with 9.5 mm corners, 1:4 fishing slopes.
/// Throws std::invalid_argument for an unknown name.
RailProfile makeRailProfile(const std::string& name);

}  // namespace scanbench
