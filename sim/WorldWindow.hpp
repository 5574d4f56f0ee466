#pragma once
/// The world around the vehicle, built tile by tile as it moves along and dropped behind it,
/// so that memory stays bounded on any length of track or road. A world no longer than a tile
/// is one tile, built once.
#include <functional>
#include <map>
#include <memory>

#include "scenes/RailWorld.hpp"
#include "scenes/RoadWorld.hpp"
#include "scenes/WorldTiling.hpp"
#include "sim/RayCaster.hpp"

namespace scanbench {

/// Rails and ballast reach this far past the track's ends.
constexpr double kRailWorldMargin_m = 0.6;

struct WorldWindowOptions {
  double tile_m = 20.0;   ///< tile length along the track (whole metres)
  double reach_m = 8.0;   ///< geometry kept this far either side of the vehicle (> sensor range)
  bool IsValid(std::string* error) const;
};

class WorldWindow {
 public:
  /// Builds tile `index` (0-based) holding stations [x0, x1) (open at the world's ends).
  using TileBuilder = std::function<World(int index, double x0, double x1)>;
  /// Throws std::invalid_argument on invalid options (the world's or the window's).
  WorldWindow(TileBuilder build, double length_m, double margin_m, const WorldWindowOptions& options = {});
  static WorldWindow rail(const RailWorldOptions& world, const WorldWindowOptions& options = {});
  /// The first tile carries the road's true profiles (they span the whole road).
  static WorldWindow road(const RoadWorldOptions& world, const WorldWindowOptions& options = {});

  /// Builds the tiles within reach of `station` and drops those out of it.
  void moveTo(double station);
  /// Casts against the tiles held now (valid until the next moveTo).
  const RayCaster& caster() const { return *caster_; }
  /// Geometry, materials and the truth of every defect from the first tile, without its mesh.
  const World& world() const { return info_; }
  /// Tiles held now, and triangles built so far over all tiles.
  std::size_t tiles() const { return tiles_.size(); }
  std::size_t trianglesBuilt() const { return triangles_built_; }
  const WorldWindowOptions& options() const { return options_; }

 private:
  TileBuilder build_;
  WorldWindowOptions options_;
  WorldTiling tiling_;
  std::map<int, World> tiles_;  ///< by tile index
  std::unique_ptr<RayCaster> caster_;
  World info_;
  std::size_t triangles_built_ = 0;
};

}  // namespace scanbench
