#pragma once
/// The rail world around the cart, built tile by tile as the cart moves along it and dropped
/// behind it, so that memory stays bounded on any length of track. A track no longer than a
/// tile is one tile, built once.
#include <map>
#include <memory>

#include "scenes/RailWorld.hpp"
#include "scenes/WorldTiling.hpp"
#include "sim/RayCaster.hpp"

namespace scanbench {

/// Rails and ballast reach this far past the track's ends.
constexpr double kRailWorldMargin_m = 0.6;

struct RailWorldWindowOptions {
  double tile_m = 20.0;   ///< tile length along the track (whole metres)
  double reach_m = 8.0;   ///< geometry kept this far either side of the cart (> sensor range)
  bool IsValid(std::string* error) const;
};

class RailWorldWindow {
 public:
  /// Throws std::invalid_argument on invalid options (the world's or the window's).
  explicit RailWorldWindow(const RailWorldOptions& world, const RailWorldWindowOptions& options = {});

  /// Builds the tiles within reach of `station` and drops those out of it.
  void moveTo(double station);
  /// Casts against the tiles held now (valid until the next moveTo).
  const RayCaster& caster() const { return *caster_; }
  /// Track geometry, materials and the truth of every defect: the same for all tiles (no mesh).
  const World& world() const { return info_; }
  /// Tiles held now, and triangles built so far over all tiles.
  std::size_t tiles() const { return tiles_.size(); }
  std::size_t trianglesBuilt() const { return triangles_built_; }

 private:
  RailWorldOptions world_options_;
  RailWorldWindowOptions options_;
  WorldTiling tiling_;
  std::map<int, World> tiles_;  ///< by tile index
  std::unique_ptr<RayCaster> caster_;
  World info_;
  std::size_t triangles_built_ = 0;
};

}  // namespace scanbench
