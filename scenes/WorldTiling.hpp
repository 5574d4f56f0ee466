#pragma once
/// The tiles a long world is built in: whole-metre stretches of stations, so that memory does
/// not grow with its length. A world that fits in one tile is one unbounded tile.
#include <cmath>
#include <limits>
#include <utility>

namespace scanbench {

class WorldTiling {
 public:
  /// Tiles of `tile_m` over a world of `length_m` whose parts reach `margin_m` past its ends;
  /// the first tile is open towards -inf and the last towards +inf.
  WorldTiling(double length_m, double tile_m, double margin_m) : tile_m_(tile_m) {
    if (length_m + 2 * margin_m <= tile_m) return;
    first_ = static_cast<int>(std::floor(-margin_m / tile_m));
    last_ = static_cast<int>(std::ceil((length_m + margin_m) / tile_m)) - 1;
  }
  int count() const { return last_ - first_ + 1; }
  /// The tile holding `station` (0-based, clamped to the tiles there are).
  int tileOf(double station) const {
    const int k = static_cast<int>(std::floor(station / tile_m_));
    return std::min(std::max(k, first_), last_) - first_;
  }
  /// Stations [x0, x1) of tile `i` (0-based).
  std::pair<double, double> bounds(int i) const {
    const double inf = std::numeric_limits<double>::infinity();
    const int k = first_ + i;
    return {k == first_ ? -inf : k * tile_m_, k == last_ ? inf : (k + 1) * tile_m_};
  }

 private:
  double tile_m_;
  int first_ = 0, last_ = 0;
};

}  // namespace scanbench
