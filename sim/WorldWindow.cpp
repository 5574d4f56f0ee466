#include "sim/WorldWindow.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <vector>

namespace scanbench {

bool WorldWindowOptions::IsValid(std::string* error) const {
  if (!(tile_m >= 1 && tile_m == std::round(tile_m)) || !(reach_m > 0)) {
    if (error) *error = "window: tile_m must be whole metres >= 1 and reach_m > 0";
    return false;
  }
  return true;
}

namespace {

const WorldWindowOptions& checked(const WorldWindowOptions& options) {
  std::string error;
  if (!options.IsValid(&error)) throw std::invalid_argument(error);
  return options;
}

}  // namespace

WorldWindow::WorldWindow(TileBuilder build, double length_m, double margin_m, const WorldWindowOptions& options)
    : build_(std::move(build)), options_(checked(options)), tiling_(length_m, options_.tile_m, margin_m) {
  moveTo(0.0);
}

WorldWindow WorldWindow::rail(const RailWorldOptions& world, const WorldWindowOptions& options) {
  std::string error;
  if (!world.IsValid(&error)) throw std::invalid_argument(error);
  return WorldWindow([world](int, double x0, double x1) { return buildRailWorldTile(world, x0, x1); },
                     world.length_m, kRailWorldMargin_m, options);
}

WorldWindow WorldWindow::road(const RoadWorldOptions& world, const WorldWindowOptions& options) {
  std::string error;
  if (!world.IsValid(&error)) throw std::invalid_argument(error);
  return WorldWindow([world](int k, double x0, double x1) { return buildRoadWorldTile(world, x0, x1, k == 0); },
                     world.length_m, 0.0, options);
}

void WorldWindow::moveTo(double station) {
  std::vector<int> wanted;
  for (int k = tiling_.tileOf(station - options_.reach_m); k <= tiling_.tileOf(station + options_.reach_m); ++k)
    wanted.push_back(k);
  bool changed = false;
  for (auto it = tiles_.begin(); it != tiles_.end();) {
    const bool keep = std::find(wanted.begin(), wanted.end(), it->first) != wanted.end();
    changed |= !keep;
    it = keep ? std::next(it) : tiles_.erase(it);
  }
  for (int k : wanted) {
    if (tiles_.count(k)) continue;
    const auto [x0, x1] = tiling_.bounds(k);
    World tile = build_(k, x0, x1);
    triangles_built_ += tile.mesh.triangles.size();
    if (info_.type.empty()) {
      info_ = tile;
      info_.mesh = TriangleMesh{};
    }
    tiles_.emplace(k, std::move(tile));
    changed = true;
  }
  if (!changed && caster_) return;
  std::vector<const TriangleMesh*> meshes;
  for (const auto& [k, tile] : tiles_) meshes.push_back(&tile.mesh);
  caster_.reset();  // free the old scene before building the new one
  caster_ = std::make_unique<RayCaster>(meshes);
}

}  // namespace scanbench
