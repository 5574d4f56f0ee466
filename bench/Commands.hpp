#pragma once
/// The `scanbench` subcommands (shared/DESIGN.md "The command line"). Each writes its output
/// into a temporary directory that is renamed into place only when complete.
#include <string>
#include <vector>

namespace scanbench {

struct RunArgs {
  std::string scenario;
  std::string out;
  std::vector<std::string> sets;
};
struct SimulateArgs {
  std::string scenario;
  std::string out;
  std::vector<std::string> sets;
  std::string run = "inspection";  ///< survey | inspection
  bool vehicle_only = false;       ///< cart/ streams and truth only
};
struct ProcessArgs {
  std::string dataset;
  std::string out;
  std::string prior_map;
  std::string method = "ours";      ///< registration.method names
  std::string mapping = "chain";    ///< chain | posegraph
  int posegraph_span = 4;           ///< skip edges to 2 .. this many frames back
  bool no_odometry = false;         ///< ignore cart/odometry.txt
  bool road_profile = false;        ///< wheel-path profiles and IRI (road_profile.csv)
  std::string inspection = "thesis"; ///< change detection against the prior: thesis | ours
};
struct ScoreArgs {
  std::string dir;
  std::string truth;
  double tolerance_m = 0.05;
};

struct SceneArgs {
  std::string scenario;
  std::string export_ply;
  std::string top_view_png;        ///< default: the PLY's name with .png
  std::string truth_dir;           ///< if set: defects.json, world.json (road_profile.csv)
  std::vector<std::string> sets;
  std::string run = "inspection";  ///< survey (no defects) | inspection
};

int commandRun(const RunArgs& args);
int commandScene(const SceneArgs& args);
int commandSimulate(const SimulateArgs& args);
int commandProcess(const ProcessArgs& args);
int commandScore(const ScoreArgs& args);

}  // namespace scanbench
