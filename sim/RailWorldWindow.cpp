#include "sim/RailWorldWindow.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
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

RailWorldWindow::RailWorldWindow(const RailWorldOptions& world, const RailWorldWindowOptions& options)
    : world_options_(world), options_(options) {
  std::string error;
  if (!options_.IsValid(&error)) throw std::invalid_argument(error);
  // A short track is one tile holding everything (the rails and bed reach 0.6 m past its ends).
  single_ = world.length_m + 1.2 <= options_.tile_m;
  moveTo(0.0);
}

void RailWorldWindow::moveTo(double station) {
  const double inf = std::numeric_limits<double>::infinity();
  std::vector<long> wanted;
  if (single_) {
    wanted = {0};
  } else {
    const long first = static_cast<long>(std::floor((station - options_.reach_m) / options_.tile_m));
    const long last = static_cast<long>(std::floor((station + options_.reach_m) / options_.tile_m));
    for (long k = first; k <= last; ++k) wanted.push_back(k);
  }
  bool changed = false;
  for (auto it = tiles_.begin(); it != tiles_.end();) {
    const bool keep = std::find(wanted.begin(), wanted.end(), it->first) != wanted.end();
    changed |= !keep;
    it = keep ? std::next(it) : tiles_.erase(it);
  }
  for (long k : wanted) {
    if (tiles_.count(k)) continue;
    const double x0 = single_ ? -inf : k * options_.tile_m, x1 = single_ ? inf : (k + 1) * options_.tile_m;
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
