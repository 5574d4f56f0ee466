#include "sim/RailWorldWindow.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <vector>

namespace scanbench {

bool RailWorldWindowOptions::IsValid(std::string* error) const {
  if (!(tile_m >= 1 && tile_m == std::round(tile_m)) || !(reach_m > 0)) {
    if (error) *error = "window: tile_m must be whole metres >= 1 and reach_m > 0";
    return false;
  }
  return true;
}

namespace {

const RailWorldWindowOptions& checked(const RailWorldWindowOptions& options) {
  std::string error;
  if (!options.IsValid(&error)) throw std::invalid_argument(error);
  return options;
}

}  // namespace

RailWorldWindow::RailWorldWindow(const RailWorldOptions& world, const RailWorldWindowOptions& options)
    : world_options_(world),
      options_(checked(options)),
      tiling_(world.length_m, options_.tile_m, kRailWorldMargin_m) {
  moveTo(0.0);
}

void RailWorldWindow::moveTo(double station) {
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
    World tile = buildRailWorldTile(world_options_, x0, x1);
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
