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

/// One cut spike: tie index, rail (0 left, 1 right), spike (0 gauge side, 1 field side).
struct SpikeRef {
  int tie = 0;
  int rail = 0;
  int spike = 0;
};

/// A foreign object (a ballast stone) lying on a railhead at x.
struct RailheadObjectSpec {
  double x_m = 0.0;
  int rail = 0;
  double size_mm = 40.0;
};

/// A foreign object (a stone, a lost part) lying in the gauge at (x, y): on a tie or in a crib.
struct GaugeObjectSpec {
  double x_m = 0.0;
  double y_m = 0.0;
  double size_mm = 60.0;
};

/// A joint bolt: joint index (along x), rail (0 left, 1 right), bolt (0..3, or 0..5 on 36 in
/// bars, along x).
struct BoltRef {
  int joint = 0;
  int rail = 0;
  int bolt = 0;
};

/// Gauge widening: `rail` moved outwards by `widening_mm` over [x_m, x_m + length_m] (an
/// abrupt step at both ends, as where the fastenings have let go).
struct GaugeWideningSpec {
  double x_m = 0.0;
  double length_m = 2.0;
  double widening_mm = 10.0;
  int rail = 1;
};

/// A weed growing at (x, y): a dense tuft of blades up to `height_mm`.
struct VegetationSpec {
  double x_m = 0.0;
  double y_m = 0.0;
  double height_mm = 100.0;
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
  /// Dipped joints: each railhead sags by `joint_dip_m` at its joints, over a raised-cosine
  /// `joint_dip_length_m` long (an in-service joint: 1 mm over 0.6 m, 10 mrad in all); the
  /// vehicle's wheels ride the same sag. 0: straight through the joint.
  double joint_dip_m = 0.001;
  double joint_dip_length_m = 0.6;
  double ballast_stones_per_m2 = 1500.0;  ///< covers the cribs (seen in `scanbench scene`)
  double stone_min_m = 0.019;           ///< gradation 3/4 in ...
  double stone_max_m = 0.0635;          ///< ... 2.5 in
  bool joint_bars = true;               ///< joint bars with bolts at every joint
  int joint_bar_in = 24;                ///< 24 (4 bolts) or 36 (6 bolts)
  double rail_cant_n = 40.0;            ///< rails canted 1:N towards the gauge on their plates; 0 upright
  double grass_tufts_per_m2 = 0.0;      ///< background vegetation in cribs and shoulders
  std::vector<RaisedSpikeSpec> raised_spikes;
  std::vector<SpikeRef> missing_spikes;
  std::vector<RailheadObjectSpec> railhead_objects;
  std::vector<GaugeObjectSpec> gauge_objects;
  std::vector<VegetationSpec> vegetation;   ///< vegetation growth (defects)
  std::vector<BoltRef> missing_bolts;       ///< joint bolts gone (head and nut)
  std::vector<GaugeWideningSpec> gauge_widening;
  TrackAlignmentOptions alignment;          ///< curves and grade; default straight and level
  bool IsValid(std::string* error) const;
};

/// Rail-joint positions along x.
std::vector<double> railJointPositions(const RailWorldOptions& options);

/// Tie centres along x (deterministic from the seed).
std::vector<double> railTiePositions(const RailWorldOptions& options);

/// `count` distinct spikes (none of `exclude`) from `seed`.
std::vector<SpikeRef> randomSpikes(int count, std::uint64_t seed, int tie_count,
                                   const std::vector<SpikeRef>& exclude = {});

/// Builds the world; throws std::invalid_argument on invalid options.
World buildRailWorld(const RailWorldOptions& options);

/// The part of the world whose stations lie in [x0, x1): rails and bed cut at the ends, every
/// other part by its own station. Tiles side by side make up buildRailWorld's world exactly;
/// geometry and truth (all defects) are those of the whole world.
World buildRailWorldTile(const RailWorldOptions& options, double x0, double x1);

/// Material ids of the rail world.
enum RailMaterial : std::uint16_t {
  kRailHead = 0, kRailWeb, kTie, kTiePlate, kSpike, kBallastBed, kStone0, kStone1, kStone2, kStone3,
  kJointBar, kForeignObject, kVegetation
};

}  // namespace scanbench
