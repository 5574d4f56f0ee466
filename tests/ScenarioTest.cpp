// Scenario parsing: defaults, --set overrides, and random defects resolved deterministically.
#include <gtest/gtest.h>

#include <fstream>

#include "TestWorlds.hpp"
#include "bench/Scenario.hpp"
#include "core/Error.hpp"

namespace scanbench {
namespace {

std::string scenarioFile(const std::string& name, const std::string& text) {
  const std::string path = testing::tempDir("scenario_" + name) + "/s.yaml";
  std::ofstream(path) << text;
  return path;
}

TEST(Scenario, SetOverridesAndDefaults) {
  const std::string path = scenarioFile("set", "seed: 3\nworld: {length_m: 12}\n");
  const Scenario sc = loadScenario(path, {"vehicle.speed_mps=0.5", "cameras.fps=5", "world.rail_section=136RE"});
  EXPECT_EQ(sc.seed, 3u);
  EXPECT_DOUBLE_EQ(sc.world.length_m, 12.0);
  EXPECT_DOUBLE_EQ(sc.simulation.cart.speed_mps, 0.5);
  EXPECT_DOUBLE_EQ(sc.simulation.fps, 5.0);
  EXPECT_EQ(sc.world.section, "136RE");
  EXPECT_DOUBLE_EQ(sc.world.ballast_stones_per_m2, RailWorldOptions{}.ballast_stones_per_m2);
  const Scenario g = loadScenario(path, {"world.ballast_gradation_in=[1, 3]"});
  EXPECT_DOUBLE_EQ(g.world.stone_min_m, 0.0254);
  EXPECT_DOUBLE_EQ(g.world.stone_max_m, 3 * 0.0254);
  EXPECT_THROW(loadScenario(path, {"world.ballast_gradation_in=[3, 1]"}), InputError);
  EXPECT_THROW(loadScenario(path, {"cameras"}), InputError);            // no '='
  EXPECT_THROW(loadScenario(path, {"world.length_m=[1, 2"}), InputError);  // bad YAML value
}

TEST(Scenario, RandomDefectsTakeTurnsAndRepeat) {
  const std::string path = scenarioFile("random", R"(seed: 5
world: {length_m: 8}
defects:
  raised_spikes: [{tie: 1, rail: left, spike: gauge, height_mm: 12}]
  random: {count: 8, types: [raised_spike, missing_spike, foreign_object, vegetation]}
)");
  const Scenario a = loadScenario(path), b = loadScenario(path);
  EXPECT_EQ(a.raised_spikes.size(), 1u + 2u);
  EXPECT_EQ(a.missing_spikes.size(), 2u);
  EXPECT_EQ(a.railhead_objects.size(), 2u);
  EXPECT_EQ(a.vegetation.size(), 2u);
  for (std::size_t i = 0; i < a.raised_spikes.size(); ++i) {
    EXPECT_EQ(a.raised_spikes[i].tie, b.raised_spikes[i].tie);
    EXPECT_EQ(a.raised_spikes[i].height_mm, b.raised_spikes[i].height_mm);
  }
  for (const auto& m : a.missing_spikes)  // never the listed spike
    EXPECT_FALSE(m.tie == 1 && m.rail == 0 && m.spike == 0);
  // The world builds with all of them and lists every one in its truth.
  EXPECT_EQ(buildRailWorld(a.inspectionWorld()).defects.size(), 9u);
}

}  // namespace
}  // namespace scanbench
