#include "scenes/RailProfile.hpp"

#include <cmath>
#include <stdexcept>

namespace scanbench {

namespace {

struct Dimensions {
  double height, head_width, base_width, web, head_depth, base_edge;
};

RailProfile build(const std::string& name, const Dimensions& d) {
  RailProfile p;
  p.name = name;
  p.height_m = d.height;
  p.head_width_m = d.head_width;
  p.base_width_m = d.base_width;
  p.web_thickness_m = d.web;
  p.base_edge_thickness_m = d.base_edge;
  const double hb = d.base_width / 2, hh = d.head_width / 2, hw = d.web / 2;
  const double fillet = 0.0127;  // web-to-flange fillet reach (1/2 in)
  // Right half (y >= 0), from the bottom centre up to the crown centre.
  std::vector<Eigen::Vector2d> half;
  auto add = [&](double y, double z) { half.emplace_back(y, z); };
  add(0.0, 0.0);
  add(hb, 0.0);
  add(hb, d.base_edge);
  // Base top: 1:4 slope up towards the web, then the fillet into the web.
  const double z_flange_root = d.base_edge + (hb - hw - fillet) / 4.0;
  add(hw + fillet, z_flange_root);
  add(hw + 0.3 * fillet, z_flange_root + 0.6 * fillet);
  add(hw, z_flange_root + 1.2 * fillet);
  // Web up to the head's underside fillet; head underside at 1:4 outwards.
  const double z_head_side_bottom = d.height - d.head_depth;
  const double z_under_root = z_head_side_bottom - (hh - hw - fillet) / 4.0;
  add(hw, z_under_root - 1.2 * fillet);
  p.fishing_bottom_m = z_flange_root + 1.2 * fillet;
  p.fishing_top_m = z_under_root - 1.2 * fillet;
  add(hw + 0.3 * fillet, z_under_root - 0.6 * fillet);
  add(hw + fillet, z_under_root);
  add(hh, z_head_side_bottom);
  // Head side, slightly tapered (1:20), up to the corner radius.
  const double corner = 0.0095, crown = 0.254;
  const double y_side_top = hh - 0.002;
  const double z_corner_centre = d.height - corner - 0.0012;
  add(y_side_top, z_corner_centre);
  for (int k = 1; k <= 4; ++k) {  // corner arc, 0..~80 deg
    const double a = k * (M_PI / 2 * 0.9) / 4;
    add(y_side_top - corner + corner * std::cos(a), z_corner_centre + corner * std::sin(a));
  }
  for (int k = 6; k >= 1; --k) {  // crown arc of radius 254 mm towards the centre
    const double y = k * (y_side_top - corner) / 7;
    add(y, d.height - (crown - std::sqrt(crown * crown - y * y)));
  }
  add(0.0, d.height);
  // Close the loop with the mirrored left half (y < 0), crown centre back down to the bottom.
  p.vertices = half;
  for (int i = int(half.size()) - 2; i >= 1; --i) p.vertices.emplace_back(-half[i].x(), half[i].y());
  // Edge i -> i+1 is running surface (polished) when both ends lie on the upper head.
  const double z_running = z_head_side_bottom + 0.3 * d.head_depth;
  for (std::size_t i = 0; i < p.vertices.size(); ++i) {
    const auto& a = p.vertices[i];
    const auto& b = p.vertices[(i + 1) % p.vertices.size()];
    p.is_head.push_back(a.y() >= z_running && b.y() >= z_running);
  }
  return p;
}

}  // namespace

RailProfile makeRailProfile(const std::string& name) {
  if (name == "115RE") return build(name, {0.16828, 0.06906, 0.13970, 0.01588, 0.04286, 0.0111});
  if (name == "136RE") return build(name, {0.18574, 0.07461, 0.15240, 0.01746, 0.04921, 0.0114});
  throw std::invalid_argument("unknown rail section '" + name + "' (expected 115RE or 136RE)");
}

}  // namespace scanbench
