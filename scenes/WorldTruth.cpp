#include "scenes/WorldTruth.hpp"

#include <cstdio>
#include <filesystem>
#include <nlohmann/json.hpp>

#include "core/AtomicFile.hpp"

namespace scanbench {

namespace {

void writeText(const std::string& path, const std::string& text) {
  AtomicOfstream f(path);
  f.stream() << text;
  f.commit();
}

}  // namespace

void writeWorldTruth(const World& world, const std::string& dir,
                     const std::vector<int>* observed_frames) {
  std::filesystem::create_directories(dir);
  nlohmann::json defects = nlohmann::json::array();
  for (std::size_t i = 0; i < world.defects.size(); ++i) {
    const TrueDefect& d = world.defects[i];
    nlohmann::json j = {{"id", d.id}, {"type", d.type},
                        {"x", d.position.x()}, {"y", d.position.y()}, {"z", d.position.z()}};
    if (observed_frames) j["observed_frames"] = observed_frames->at(i);
    if (d.type == "pothole") {
      j["depth_mm"] = -d.height_mm;
      j["diameter_m"] = d.size_m;
    } else if (d.type == "crack") {
      j["crack_type"] = d.kind;
      j["depth_mm"] = -d.height_mm;
      j["width_mm"] = d.width_mm;
      j["length_m"] = d.size_m;
    } else if (d.type == "loose_gravel") {
      j["largest_stone_mm"] = d.height_mm;
      j["diameter_m"] = d.size_m;
    } else if (d.type == "patch") {
      j["height_mm"] = d.height_mm;
      j["length_m"] = d.size_m;
    } else if (d.type == "missing_bolt") {
      j["length_m"] = d.size_m;  // head to nut
    } else if (d.type == "gauge_widening") {
      j["widening_mm"] = d.height_mm;
      j["length_m"] = d.size_m;
    } else if (d.height_mm != 0) {
      j["height_mm"] = d.height_mm;
    }
    if (d.type == "foreign_object" && !d.kind.empty()) j["location"] = d.kind;
    if (d.rail >= 0) j["rail"] = d.rail == 0 ? "left" : "right";
    if (d.tie >= 0) {
      j["tie"] = d.tie;
      j["spike"] = d.spike;
    }
    defects.push_back(j);
  }
  writeText(dir + "/defects.json",
            nlohmann::json{{"frame", "world"}, {"units", "m"}, {"defects", defects}}.dump(2) + "\n");

  nlohmann::json materials = nlohmann::json::array();
  for (const auto& m : world.materials)
    materials.push_back({{"name", m.name},
                         {"albedo_rgb", {m.albedo_rgb.x(), m.albedo_rgb.y(), m.albedo_rgb.z()}},
                         {"nir_reflectivity", m.nir_reflectivity},
                         {"specular", m.specular},
                         {"texture_contrast", m.texture_contrast}});
  nlohmann::json w = {{"type", world.type}, {"materials", materials}};
  if (!world.mesh.triangles.empty()) w["triangles"] = world.mesh.triangles.size();
  if (world.type == "rail") {
    const RailGeometry& g = world.rail;
    w.update({{"length_m", g.length_m},
              {"gauge_m", g.gauge_m},
              {"rail_top_z_m", g.rail_top_z_m},
              {"rail_center_y_m", {g.rail_center_y_m[0], g.rail_center_y_m[1]}},
              {"joint_x_m", g.joint_x_m},
              {"tie_x_m", g.tie_x_m}});
  } else {
    const RoadGeometry& g = world.road;
    w.update({{"length_m", g.length_m},
              {"width_m", g.width_m},
              {"iso8608_class", g.iso_class},
              {"wheel_path_y_m", {g.wheel_path_y_m[0], g.wheel_path_y_m[1]}},
              {"iri_m_per_km", {{"left", g.iri_left_m_per_km}, {"right", g.iri_right_m_per_km}}},
              {"segment_iri_m_per_km",
               {{"segment_m", 10.0}, {"left", g.segment_iri_left}, {"right", g.segment_iri_right}}}});
    std::string csv = "x_m,z_left_m,z_right_m\n";
    char line[96];
    for (std::size_t i = 0; i < g.z_left_m.size(); ++i) {
      std::snprintf(line, sizeof line, "%.4f,%.7f,%.7f\n", i * g.profile_dx_m, g.z_left_m[i], g.z_right_m[i]);
      csv += line;
    }
    writeText(dir + "/road_profile.csv", csv);
  }
  writeText(dir + "/world.json", w.dump(2) + "\n");
}

}  // namespace scanbench
