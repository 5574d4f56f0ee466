#pragma once
/// Scenario files (YAML): strict parsing into the option structs of scenes/, sim/ and core/,
/// with `--set key=value` overrides. Unknown keys and out-of-range values are InputErrors that
/// name the file, the key and what was expected.
#include <cstdint>
#include <string>
#include <vector>

#include "core/Pipeline.hpp"
#include "core/RoadProfile.hpp"
#include "scenes/RailWorld.hpp"
#include "scenes/RoadWorld.hpp"
#include "sim/RunSimulator.hpp"

namespace scanbench {

struct RandomDefectOptions {
  int count = 0;
  std::uint64_t seed = 0;
  std::vector<std::string> types = {"raised_spike"};
  double height_min_mm = 10.0;
  double height_max_mm = 30.0;
  double size_min_mm = 20.0;   ///< foreign objects, on a railhead or in the gauge
  double size_max_mm = 60.0;
};

struct Scenario {
  std::string path;
  std::string name;                      ///< file stem
  std::uint64_t seed = 1;
  std::uint64_t noise_seed = 0;          ///< sensor noise of both runs; 0: from `seed`
  std::string world_type = "rail";       ///< rail | road
  RailWorldOptions world;                ///< without defects (the survey's world)
  RoadWorldOptions road;                 ///< world.type road: with its potholes
  std::vector<RaisedSpikeSpec> raised_spikes;  ///< explicit and random, resolved
  std::vector<SpikeRef> missing_spikes;        ///< explicit and random, resolved
  std::vector<RailheadObjectSpec> railhead_objects;
  std::vector<GaugeObjectSpec> gauge_objects;
  std::vector<VegetationSpec> vegetation;
  std::vector<BoltRef> missing_bolts;
  std::vector<GaugeWideningSpec> gauge_widening;
  SimulationOptions simulation;          ///< survey run; the inspection run differs by the below
  double inspection_start_offset_m = 0.03;
  PipelineOptions pipeline;
  std::string registration_method = "ours";
  std::string mapping_global = "chain";
  /// mapping.registration_bias's files, resolved (their bias is in pipeline.registration_bias).
  std::vector<std::string> registration_bias;
  std::string inspection_method = "thesis";
  double match_tolerance_m = 0.05;
  RoadProfileOptions road_profile;      ///< road worlds: the wheel-path profiles and IRI

  /// World of the inspection run: the same track with the defects injected.
  RailWorldOptions inspectionWorld() const;
  /// Simulation options of each run (noise seeds differ; the inspection run starts offset).
  SimulationOptions surveySimulation() const;
  SimulationOptions inspectionSimulation() const;
};

/// Loads `path`, applies `sets` ("key=value", value read as YAML) in order, validates.
Scenario loadScenario(const std::string& path, const std::vector<std::string>& sets = {});

}  // namespace scanbench
