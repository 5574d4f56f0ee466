#pragma once
/// Trade studies: a base scenario run over the grid of some keys' values (`scanbench sweep`),
/// one row per case in results.csv, resumable, in parallel on this machine or as a Slurm job
/// array on a cluster.
#include <string>
#include <utility>
#include <vector>

namespace scanbench {

/// One axis: a scenario key and its values (YAML scalars, as `--set` takes them), or several
/// keys varied together (`"vehicle.speed_mps,world.length_m": [[0.1, 3], [2, 10]]`).
struct SweepAxis {
  std::vector<std::string> keys;
  std::vector<std::vector<std::string>> values;  ///< per value, one per key
};

struct SweepSpec {
  std::string path;                 ///< the sweep file
  std::string base;                 ///< the base scenario (resolved against the sweep file)
  std::vector<std::string> sets;    ///< key=value applied to every case
  std::vector<SweepAxis> axes;
};

struct SweepCase {
  int index = 0;
  std::string id;                   ///< case_0000 ...
  std::vector<std::pair<std::string, std::string>> values;  ///< one per axis key
  std::vector<std::string> sets;    ///< the spec's sets, then the axes' key=value
};

/// Reads a sweep file: `base` (required), `set` (a map), `axes` (a map of key to a list, or to
/// {from, to, step} or {from, to, count[, spacing: linear|log]}; of "key1,key2" to a list of
/// lists). Unknown keys, empty axes and
/// malformed ranges are InputErrors naming the file and key.
SweepSpec loadSweep(const std::string& path);

/// The full grid, in the axes' order (the last varies fastest).
std::vector<SweepCase> expandSweep(const SweepSpec& spec);

struct SweepArgs {
  std::string sweep;
  std::string out;
  int jobs = 0;              ///< cases at once (0: one per core)
  int threads = 0;           ///< threads per case (0: cores / jobs)
  int case_index = -1;       ///< run this case only (a Slurm array task)
  bool emit_slurm = false;   ///< write DIR/sweep.sbatch and stop
  bool slurm = false;        ///< submit it (sbatch --wait), then assemble results.csv
};

int commandSweep(const SweepArgs& args);

}  // namespace scanbench
