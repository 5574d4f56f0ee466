// Sweep files: axes as lists, ranges and keys varied together; the grid's order; bad files.
#include <gtest/gtest.h>

#include <fstream>

#include "TestWorlds.hpp"
#include "bench/Sweep.hpp"
#include "core/Error.hpp"

namespace scanbench {
namespace {

std::string writeFile(const std::string& dir, const std::string& name, const std::string& text) {
  std::ofstream(dir + "/" + name) << text;
  return dir + "/" + name;
}

TEST(Sweep, ExpandsListsRangesAndLinkedKeysIntoTheGrid) {
  const std::string dir = testing::tempDir("sweepspec");
  writeFile(dir, "base.yaml", "seed: 1\n");
  const std::string path = writeFile(dir, "s.yaml", R"(base: base.yaml
set: {world.length_m: 4, cameras.fps: 5}
axes:
  vehicle.speed_mps: {from: 0.1, to: 0.3, step: 0.1}
  cameras.distance_m, cameras.angle_deg: [[0.5, 0], [1.0, 45]]
  sensor.noise_a0_mm: {from: 1, to: 100, count: 3, spacing: log}
)");
  const SweepSpec spec = loadSweep(path);
  EXPECT_EQ(spec.base, dir + "/base.yaml");  // relative to the sweep file
  ASSERT_EQ(spec.sets.size(), 2u);
  EXPECT_EQ(spec.sets[0], "world.length_m=4");
  ASSERT_EQ(spec.axes.size(), 3u);
  EXPECT_EQ(spec.axes[0].values, (std::vector<std::vector<std::string>>{{"0.1"}, {"0.2"}, {"0.3"}}));
  EXPECT_EQ(spec.axes[1].keys, (std::vector<std::string>{"cameras.distance_m", "cameras.angle_deg"}));
  EXPECT_EQ(spec.axes[2].values, (std::vector<std::vector<std::string>>{{"1"}, {"10"}, {"100"}}));
  const auto cases = expandSweep(spec);
  ASSERT_EQ(cases.size(), 18u);
  // The last axis varies fastest; linked keys move together.
  EXPECT_EQ(cases[0].id, "case_0000");
  EXPECT_EQ(cases[1].values.back().second, "10");
  EXPECT_EQ(cases[3].values[1], (std::pair<std::string, std::string>{"cameras.distance_m", "1.0"}));
  EXPECT_EQ(cases[3].values[2], (std::pair<std::string, std::string>{"cameras.angle_deg", "45"}));
  EXPECT_EQ(cases[17].values[0].second, "0.3");
  EXPECT_EQ(cases[17].sets.front(), "world.length_m=4");
  EXPECT_EQ(cases[17].sets.back(), "sensor.noise_a0_mm=100");
}

TEST(Sweep, BadFilesNameTheFileAndKey) {
  const std::string dir = testing::tempDir("sweepbad");
  writeFile(dir, "base.yaml", "seed: 1\n");
  const auto error = [&](const std::string& text) {
    try {
      loadSweep(writeFile(dir, "bad.yaml", text));
    } catch (const InputError& e) {
      return std::string(e.what());
    }
    return std::string("(no error)");
  };
  EXPECT_NE(error("axes: {a: [1]}\n").find("missing 'base'"), std::string::npos);
  EXPECT_NE(error("base: nowhere.yaml\naxes: {a: [1]}\n").find("nowhere.yaml"), std::string::npos);
  EXPECT_NE(error("base: base.yaml\naxes: {a: [1]}\nextra: 1\n").find("unknown key 'extra'"), std::string::npos);
  EXPECT_NE(error("base: base.yaml\naxes: {}\n").find("'axes' must be a non-empty map"), std::string::npos);
  EXPECT_NE(error("base: base.yaml\naxes: {a: {from: 1, to: 0, step: 1}}\n").find("axes.a"), std::string::npos);
  EXPECT_NE(error("base: base.yaml\naxes: {a: {from: 1, to: 2}}\n").find("'step' or 'count'"), std::string::npos);
  EXPECT_NE(error("base: base.yaml\naxes: {\"a, b\": [[1, 2], [3]]}\n").find("axes.a, b[1]"), std::string::npos);
  EXPECT_NE(error("base: base.yaml\naxes: {a: [1, 2\n").find(dir + "/bad.yaml:"), std::string::npos);
}

}  // namespace
}  // namespace scanbench
