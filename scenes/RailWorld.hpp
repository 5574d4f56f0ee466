#pragma once
/// Procedural rail track: two rails of a real section on tie plates and timber ties, cut
/// spikes, rail joints with gaps, a ballast bed of individual stones.
#include <cstdint>
#include <string>
#include <vector>

#include "scenes/World.hpp"

namespace scanbench {

/// A raised cut spike: which tie, which rail (0 left +y, 1 right -y), which spike (0 gauge side,
/// 1 field side), raised by `height_mm`.
struct RaisedSpikeSpec {
  int tie = 0;
  int rail = 0;
  int spike = 0;
  double height_mm = 10.0;
};

struct RailWorldOptions {
  std::uint64_t seed = 1;
  double length_m = 10.0;
  std::string section = "115RE";
  double gauge_m = 1.435;
  double tie_spacing_m = 0.4953;        ///< 19.5 in centres
  double tie_spacing_jitter_m = 0.01;
  double tie_skew_deg = 0.5;
  double rail_length_m = 11.887;        ///< 39 ft between joints
  double first_joint_x_m = 4.0;
  double joint_gap_m = 0.006;
  double ballast_stones_per_m2 = 450.0;
  double stone_min_m = 0.019;           ///< gradation 3/4 in ...
  double stone_max_m = 0.0635;          ///< ... 2.5 in
  std::vector<RaisedSpikeSpec> raised_spikes;
  bool IsValid(std::string* error) const;
};

/// Tie centres along x (deterministic from the seed).
std::vector<double> railTiePositions(const RailWorldOptions& options);

/// `count` distinct raised spikes at random ties/rails/sides with heights uniform in
/// [min_mm, max_mm], from `seed`.
std::vector<RaisedSpikeSpec> randomRaisedSpikes(int count, std::uint64_t seed, double min_mm,
                                                double max_mm, int tie_count);

/// Builds the world; throws std::invalid_argument on invalid options.
World buildRailWorld(const RailWorldOptions& options);

/// Material ids of the rail world.
enum RailMaterial : std::uint16_t {
  kRailHead = 0, kRailWeb, kTie, kTiePlate, kSpike, kBallastBed, kStone0, kStone1, kStone2, kStone3
};

}  // namespace scanbench
