#include "bench/Sweep.hpp"

#include <fcntl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <set>
#include <sstream>
#include <thread>
#include <yaml-cpp/yaml.h>

#include "bench/HtmlReport.hpp"
#include "bench/JsonFiles.hpp"
#include "bench/Scenario.hpp"
#include "core/AtomicFile.hpp"
#include "core/Error.hpp"

namespace fs = std::filesystem;
using nlohmann::json;

namespace scanbench {

namespace {

std::string formatNumber(double v) {
  char b[64];
  std::snprintf(b, sizeof b, "%.10g", v);
  return b;
}

std::string scalarText(const YAML::Node& n, const std::string& where) {
  if (!n.IsScalar()) throw InputError(where + ": expected a scalar value");
  return n.Scalar();
}

std::vector<std::string> axisValues(const YAML::Node& n, const std::string& where) {
  std::vector<std::string> values;
  if (n.IsSequence()) {
    for (std::size_t i = 0; i < n.size(); ++i) values.push_back(scalarText(n[i], where + "[" + std::to_string(i) + "]"));
  } else if (n.IsMap()) {
    std::set<std::string> known = {"from", "to", "step", "count", "spacing"};
    for (const auto& kv : n)
      if (!known.count(kv.first.as<std::string>()))
        throw InputError(where + "." + kv.first.as<std::string>() + ": unknown range key (from, to, step, count, spacing)");
    if (!n["from"] || !n["to"]) throw InputError(where + ": a range needs 'from' and 'to'");
    const double from = n["from"].as<double>(), to = n["to"].as<double>();
    if (n["step"] && n["count"]) throw InputError(where + ": give 'step' or 'count', not both");
    if (n["step"]) {
      const double step = n["step"].as<double>();
      if (!(step > 0) || to < from) throw InputError(where + ": 'step' must be > 0 and 'to' >= 'from'");
      const long k = std::lround(std::floor((to - from) / step + 1e-9));
      if (k > 10000) throw InputError(where + ": over 10000 values");
      for (long i = 0; i <= k; ++i) values.push_back(formatNumber(from + double(i) * step));
    } else if (n["count"]) {
      const int count = n["count"].as<int>();
      const std::string spacing = n["spacing"] ? n["spacing"].as<std::string>() : "linear";
      if (count < 1 || count > 10000) throw InputError(where + ": 'count' must be in [1, 10000]");
      if (spacing != "linear" && spacing != "log") throw InputError(where + ".spacing: expected linear or log");
      if (spacing == "log" && !(from > 0 && to > 0)) throw InputError(where + ": a log range needs positive ends");
      for (int i = 0; i < count; ++i) {
        const double a = count == 1 ? 0.0 : double(i) / (count - 1);
        values.push_back(formatNumber(spacing == "log" ? from * std::pow(to / from, a) : from + a * (to - from)));
      }
    } else {
      throw InputError(where + ": a range needs 'step' or 'count'");
    }
  } else {
    values.push_back(scalarText(n, where));
  }
  if (values.empty()) throw InputError(where + ": no values");
  return values;
}

}  // namespace

SweepSpec loadSweep(const std::string& path) {
  if (!fs::exists(path)) throw InputError(path + ": sweep file not found");
  YAML::Node root;
  try {
    root = YAML::LoadFile(path);
  } catch (const YAML::Exception& e) {
    throw InputError(path + ":" + std::to_string(e.mark.line + 1) + ": " + e.msg);
  }
  if (!root.IsMap()) throw InputError(path + ": expected a map with base, set, axes");
  for (const auto& kv : root) {
    const std::string k = kv.first.as<std::string>();
    if (k != "base" && k != "set" && k != "axes")
      throw InputError(path + ": unknown key '" + k + "' (base, set, axes)");
  }
  SweepSpec spec;
  spec.path = path;
  try {
    if (!root["base"]) throw InputError(path + ": missing 'base' (the scenario every case starts from)");
    fs::path base = root["base"].as<std::string>();
    if (base.is_relative()) base = fs::path(path).parent_path() / base;
    spec.base = base.lexically_normal().string();
    if (!fs::exists(spec.base)) throw InputError(path + ": base '" + spec.base + "' not found");
    if (const YAML::Node set = root["set"]) {
      if (!set.IsMap()) throw InputError(path + ": 'set' must be a map of key: value");
      for (const auto& kv : set) {
        const std::string key = kv.first.as<std::string>();
        YAML::Emitter e;
        e << YAML::Flow << kv.second;
        spec.sets.push_back(key + "=" + e.c_str());
      }
    }
    const YAML::Node axes = root["axes"];
    if (!axes || !axes.IsMap() || axes.size() == 0) throw InputError(path + ": 'axes' must be a non-empty map");
    for (const auto& kv : axes) {
      SweepAxis axis;
      const std::string name = kv.first.as<std::string>();
      const std::string where = path + ": axes." + name;
      std::stringstream keys(name);
      for (std::string k; std::getline(keys, k, ',');) {
        k.erase(0, k.find_first_not_of(' '));
        k.erase(k.find_last_not_of(' ') + 1);
        if (k.empty()) throw InputError(where + ": empty key");
        axis.keys.push_back(k);
      }
      if (axis.keys.size() == 1) {
        for (auto& v : axisValues(kv.second, where)) axis.values.push_back({v});
      } else {
        if (!kv.second.IsSequence() || kv.second.size() == 0)
          throw InputError(where + ": keys varied together take a list of [" + std::to_string(axis.keys.size()) +
                           " values] lists");
        for (std::size_t i = 0; i < kv.second.size(); ++i) {
          const YAML::Node row = kv.second[i];
          const std::string w = where + "[" + std::to_string(i) + "]";
          if (!row.IsSequence() || row.size() != axis.keys.size())
            throw InputError(w + ": expected a list of " + std::to_string(axis.keys.size()) + " values");
          std::vector<std::string> tuple;
          for (std::size_t j = 0; j < row.size(); ++j) tuple.push_back(scalarText(row[j], w));
          axis.values.push_back(tuple);
        }
      }
      spec.axes.push_back(axis);
    }
  } catch (const YAML::Exception& e) {
    throw InputError(path + ":" + std::to_string(e.mark.line + 1) + ": " + e.msg);
  }
  std::size_t cases = 1;
  for (const auto& a : spec.axes) cases *= a.values.size();
  if (cases > 100000) throw InputError(path + ": the grid has " + std::to_string(cases) + " cases (over 100000)");
  return spec;
}

std::vector<SweepCase> expandSweep(const SweepSpec& spec) {
  std::size_t n = 1;
  for (const auto& a : spec.axes) n *= a.values.size();
  std::vector<SweepCase> cases(n);
  for (std::size_t i = 0; i < n; ++i) {
    SweepCase& c = cases[i];
    c.index = int(i);
    char id[32];
    std::snprintf(id, sizeof id, "case_%04zu", i);
    c.id = id;
    c.sets = spec.sets;
    std::size_t rest = i, stride = n;
    for (const auto& a : spec.axes) {
      stride /= a.values.size();
      const std::vector<std::string>& v = a.values[rest / stride];
      rest %= stride;
      for (std::size_t k = 0; k < a.keys.size(); ++k) {
        c.values.emplace_back(a.keys[k], v[k]);
        c.sets.push_back(a.keys[k] + "=" + v[k]);
      }
    }
  }
  return cases;
}

namespace {

std::string selfExe() {
  std::error_code ec;
  const fs::path p = fs::read_symlink("/proc/self/exe", ec);
  if (ec) throw std::runtime_error("sweep: cannot find the scanbench executable (/proc/self/exe)");
  return p.string();
}

/// Starts `scanbench --threads T run BASE --out CASE --set ...` with its output in `log`.
pid_t startCase(const std::string& exe, const SweepSpec& spec, const SweepCase& c, const std::string& out_dir,
                int threads) {
  std::vector<std::string> args = {exe, "--threads", std::to_string(threads), "run", spec.base, "--out",
                                   out_dir + "/cases/" + c.id};
  for (const auto& s : c.sets) args.insert(args.end(), {"--set", s});
  const std::string log = out_dir + "/logs/" + c.id + ".log";
  const pid_t pid = fork();
  if (pid < 0) throw std::runtime_error("sweep: fork failed");
  if (pid == 0) {
    const int fd = open(log.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    if (fd >= 0) {
      dup2(fd, 1);
      dup2(fd, 2);
      close(fd);
    }
    std::vector<char*> argv;
    for (auto& a : args) argv.push_back(a.data());
    argv.push_back(nullptr);
    execv(exe.c_str(), argv.data());
    _exit(127);
  }
  return pid;
}

/// The last line of a case's log that is an error message.
std::string errorLine(const std::string& log) {
  std::ifstream in(log);
  std::string line, last;
  while (std::getline(in, line))
    if (line.find("error:") != std::string::npos || line.find("failed:") != std::string::npos) last = line;
  return last;
}

bool caseDone(const std::string& out, const SweepCase& c) {
  return fs::exists(out + "/cases/" + c.id + "/report.json") && fs::exists(out + "/status/" + c.id + ".json");
}

void writeStatus(const std::string& out, const SweepCase& c, int exit_code, double runtime_s) {
  json s = {{"case", c.id}, {"exit_code", exit_code}, {"runtime_s", runtime_s},
            {"status", exit_code == 0 ? "done" : "failed"}};
  if (exit_code != 0) s["error"] = errorLine(out + "/logs/" + c.id + ".log");
  writeJson(out + "/status/" + c.id + ".json", s);
}


std::string csvField(const std::string& s) {
  if (s.find_first_of(",\"\n") == std::string::npos) return s;
  std::string q = "\"";
  for (char ch : s) q += ch == '"' ? std::string("\"\"") : std::string(1, ch);
  return q + "\"";
}

std::string csvNumber(double v) {
  if (!std::isfinite(v)) return "";
  char b[64];
  std::snprintf(b, sizeof b, "%.6g", v);
  return b;
}

/// One case's scores, by column name.
/// What the table needs of a case's scenario, taken when the cases are checked.
struct CaseFacts {
  double fps = 0, length_m = 0;  ///< camera 0's frame rate (the trajectory scored is camera 0's)
  double camera_fps_sum = 0;     ///< camera frames per second, all cameras
  int width = 0, height = 0;
  double cost = 0;  ///< the estimated frames of one run
};

std::map<std::string, double> caseScores(const json& report, const json& status, const CaseFacts& sc) {
  std::map<std::string, double> m;
  const json t = report.value("trajectory", json::object());
  m["frames"] = jsonNumber(t, {"poses"});
  m["failed_frames"] = jsonNumber(t, {"failed_frames"});
  m["ate_rmse_mm"] = jsonNumber(t, {"ate_rmse_m"}) * 1e3;
  m["ate_max_mm"] = jsonNumber(t, {"ate_max_m"}) * 1e3;
  m["rpe_trans_rmse_mm"] = jsonNumber(t, {"rpe_trans_rmse_m"}) * 1e3;
  m["rpe_rot_rmse_deg"] = jsonNumber(t, {"rpe_rot_rmse_deg"});
  m["drift_percent"] = jsonNumber(t, {"drift_percent"});
  m["along_track_drift_percent"] = jsonNumber(t, {"along_track_drift_percent"});
  m["cross_track_rmse_mm"] = jsonNumber(t, {"cross_track_rmse_m"}) * 1e3;
  m["survey_ate_rmse_mm"] = jsonNumber(report, {"survey", "trajectory", "ate_rmse_m"}) * 1e3;
  const json d = report.value("defects", json::object());
  for (const char* k : {"precision", "recall", "recall_observable", "f1", "true_positives", "false_positives",
                        "false_negatives", "compared_fraction"})
    m[std::string("defects_") + k] = jsonNumber(d, {k});
  m["defects_truth"] = d.contains("truth") ? double(d["truth"].size()) : NAN;
  // The smallest raised spike found and the largest missed (of those a camera saw).
  double min_found = NAN, max_missed = NAN;
  const json truth = d.value("truth", json::array()), by_type = d.value("by_type", json::object());
  for (const auto& e : truth) {
    if (e.value("type", "") != "raised_spike" || !e.contains("height_mm")) continue;
    const double h = e["height_mm"].get<double>();
    if (e.value("detected", false)) min_found = std::isnan(min_found) ? h : std::min(min_found, h);
    else if (e.value("observed_frames", 0) > 0) max_missed = std::isnan(max_missed) ? h : std::max(max_missed, h);
  }
  m["min_detected_spike_mm"] = min_found;
  m["max_missed_spike_mm"] = max_missed;
  for (const auto& [type, s] : by_type.items()) {
    m[type + "_precision"] = jsonNumber(s, {"precision"});
    m[type + "_recall"] = jsonNumber(s, {"recall"});
  }
  const json r = report.value("roughness", json::object());
  for (const char* side : {"left", "right"})
    m[std::string("iri_") + side + "_error_percent"] = jsonNumber(r, {(std::string("iri_") + side + "_error_percent").c_str()});
  m["map_rms_mm"] = jsonNumber(report, {"map", "rms_mm"});
  // Storage: what the rig writes (both runs' datasets), and the thesis's eq. 4.1 bandwidth of
  // its cameras (b r f / 2^20 MB/s; b: 16-bit depth and 24-bit registered color per pixel).
  const double bytes = jsonNumber(report, {"timing", "dataset_bytes"});
  const double fps = sc.fps;
  const double cameras = jsonNumber(report, {"scenario", "cameras"});

  m["dataset_mb"] = bytes / 1048576.0;
  // Every camera at its own rate (the sum is cameras x fps when they share one).
  const double camera_fps_sum = sc.camera_fps_sum > 0 ? sc.camera_fps_sum : cameras * fps;
  m["bandwidth_eq41_mb_s"] = 5.0 * sc.width * sc.height * camera_fps_sum / 1048576.0;
  if (m["frames"] > 0) {
    const double seconds = m["frames"] / fps;  // of the inspection run
    m["storage_mb_s"] = bytes / 2 / seconds / 1048576.0;
    m["storage_gb_per_km"] = bytes / 2 / sc.length_m * 1000.0 / 1073741824.0;
  }
  m["sim_frames_per_s"] = jsonNumber(report, {"timing", "sim_frames_per_s"});
  m["registration_ms_per_frame"] = jsonNumber(report, {"timing", "registration_ms_per_frame"});
  m["registration_ms_median"] = jsonNumber(report, {"timing", "registration_ms_median"});
  m["runtime_s"] = jsonNumber(status, {"runtime_s"});
  return m;
}

void assembleResults(const std::string& out, const SweepSpec& spec, const std::vector<SweepCase>& cases,
                     const std::vector<CaseFacts>& facts,
                     int* done_count, int* failed_count) {
  std::vector<std::map<std::string, double>> scores(cases.size());
  std::vector<std::string> status(cases.size(), "pending"), error(cases.size());
  std::vector<std::string> columns = {"frames", "failed_frames", "ate_rmse_mm", "ate_max_mm", "rpe_trans_rmse_mm",
                                      "rpe_rot_rmse_deg", "drift_percent", "along_track_drift_percent",
                                      "cross_track_rmse_mm", "survey_ate_rmse_mm", "defects_truth",
                                      "defects_precision", "defects_recall", "defects_recall_observable",
                                      "defects_f1", "defects_true_positives", "defects_false_positives",
                                      "defects_false_negatives", "defects_compared_fraction", "min_detected_spike_mm",
                                      "max_missed_spike_mm"};
  std::set<std::string> typed;
  *done_count = *failed_count = 0;
  for (std::size_t i = 0; i < cases.size(); ++i) {
    const std::string sp = out + "/status/" + cases[i].id + ".json";
    if (!fs::exists(sp)) continue;
    const json st = readJson(sp);
    status[i] = st.value("status", "failed");
    if (status[i] != "done") {
      error[i] = st.value("error", "");
      ++*failed_count;
      continue;
    }
    const std::string rp = out + "/cases/" + cases[i].id + "/report.json";
    if (!fs::exists(rp)) {
      status[i] = "pending";
      continue;
    }
    ++*done_count;
    scores[i] = caseScores(readJson(rp), st, facts[i]);
    for (const auto& [k, v] : scores[i])
      if (k.size() > 10 && (k.rfind("_precision") == k.size() - 10 || k.rfind("_recall") == k.size() - 7) &&
          k.rfind("defects_", 0) != 0)
        typed.insert(k);
  }
  columns.insert(columns.end(), typed.begin(), typed.end());
  for (const char* c : {"iri_left_error_percent", "iri_right_error_percent", "map_rms_mm", "dataset_mb",
                        "storage_mb_s", "storage_gb_per_km", "bandwidth_eq41_mb_s", "sim_frames_per_s",
                        "registration_ms_per_frame", "registration_ms_median", "runtime_s"})
    columns.push_back(c);
  AtomicOfstream csv(out + "/results.csv");
  csv.stream() << "case,status";
  for (const auto& a : spec.axes)
    for (const auto& k : a.keys) csv.stream() << "," << csvField(k);
  for (const auto& c : columns) csv.stream() << "," << c;
  csv.stream() << ",error\n";
  for (std::size_t i = 0; i < cases.size(); ++i) {
    csv.stream() << cases[i].id << "," << status[i];
    for (const auto& [k, v] : cases[i].values) csv.stream() << "," << csvField(v);
    for (const auto& c : columns) {
      const auto it = scores[i].find(c);
      csv.stream() << "," << (it == scores[i].end() ? "" : csvNumber(it->second));
    }
    csv.stream() << "," << csvField(error[i]) << "\n";
  }
  csv.commit();
}

json sweepRecord(const SweepSpec& spec, const std::vector<SweepCase>& cases) {
  json axes = json::array();
  for (const auto& a : spec.axes) axes.push_back({{"keys", a.keys}, {"values", a.values}});
  json list = json::array();
  for (const auto& c : cases) list.push_back({{"id", c.id}, {"sets", c.sets}});
  return {{"sweep", spec.path}, {"base", spec.base}, {"set", spec.sets}, {"axes", axes}, {"cases", list}};
}

std::string shellQuote(const std::string& s) {
  std::string q = "'";
  for (char ch : s) q += ch == '\'' ? std::string("'\\''") : std::string(1, ch);
  return q + "'";
}

std::string writeSbatch(const std::string& out, const SweepArgs& args, std::size_t cases, int threads) {
  const std::string path = out + "/sweep.sbatch";
  AtomicOfstream f(path);
  f.stream() << "#!/bin/bash\n"
             << "# One Slurm array task per case of " << args.sweep << " (scanbench sweep --emit-slurm).\n"
             << "# Submit: sbatch " << path << "; when every task has ended, run the same sweep\n"
             << "# command again without --slurm to assemble results.csv (finished cases are not rerun).\n"
             << "#SBATCH --job-name=scanbench-sweep\n"
             << "#SBATCH --array=0-" << cases - 1 << "\n"
             << "#SBATCH --cpus-per-task=" << threads << "\n"
             << "#SBATCH --output=" << fs::absolute(out).string() << "/logs/slurm-%A_%a.out\n"
             << "exec " << shellQuote(selfExe()) << " --threads \"${SLURM_CPUS_PER_TASK:-" << threads << "}\" sweep "
             << shellQuote(fs::absolute(args.sweep).string()) << " --out " << shellQuote(fs::absolute(out).string())
             << " --case \"$SLURM_ARRAY_TASK_ID\"\n";
  f.commit();
  fs::permissions(path, fs::perms::owner_exec | fs::perms::group_exec | fs::perms::others_exec, fs::perm_options::add);
  return path;
}

std::string formatDuration(double s) {
  char b[32];
  if (s >= 3600) std::snprintf(b, sizeof b, "%dh%02dm", int(s / 3600), int(std::fmod(s, 3600) / 60));
  else if (s >= 60) std::snprintf(b, sizeof b, "%dm%02ds", int(s / 60), int(std::fmod(s, 60)));
  else std::snprintf(b, sizeof b, "%.0fs", s);
  return b;
}

}  // namespace

int commandSweep(const SweepArgs& args) {
  const SweepSpec spec = loadSweep(args.sweep);
  const std::vector<SweepCase> cases = expandSweep(spec);
  // Every case's scenario is checked before anything runs; its frame count estimated (the
  // cases run longest first, so that the last to finish is not a long one started late).
  std::vector<CaseFacts> facts(cases.size());
  for (const auto& c : cases) {
    try {
      const Scenario sc = loadScenario(spec.base, c.sets);
      const SimulationOptions& so = sc.simulation;
      const bool road = sc.world_type == "road";
      CaseFacts& f = facts[c.index];
      f.fps = so.cameraFps(0);
      f.camera_fps_sum = so.cameraFramesPerSecond(kRigCameraCount);
      f.length_m = road ? sc.road.length_m : sc.world.length_m;
      f.width = so.sensor.intrinsics.width, f.height = so.sensor.intrinsics.height;
      const SpeedProfile profile = road ? so.trailer.profile() : so.cart.profile();
      const double start = road ? so.trailer.start_x_m : so.cart.start_x_m;
      const double t_end = profile.timeAtDistance(std::max(0.0, f.length_m - so.end_margin_m - start));
      f.cost = std::isfinite(t_end) ? std::max(0.0, t_end - so.settle_s) * so.rigFramesPerSecond() : 0.0;
    } catch (const InputError& e) {
      std::string values;
      for (const auto& [k, v] : c.values) values += (values.empty() ? "" : ", ") + k + "=" + v;
      throw InputError(args.sweep + ": " + c.id + " (" + values + "): " + e.what());
    }
  }
  const json record = sweepRecord(spec, cases);
  const std::string out = args.out;
  if (fs::exists(out)) {
    if (!fs::exists(out + "/sweep.json"))
      throw InputError(out + ": exists and is not a sweep's output (no sweep.json)");
    if (readJson(out + "/sweep.json").at("cases") != record.at("cases"))
      throw InputError(out + ": holds another sweep's cases (the grid or the sets differ); give another --out");
  }
  fs::create_directories(out + "/cases");
  fs::create_directories(out + "/logs");
  fs::create_directories(out + "/status");
  if (!fs::exists(out + "/sweep.json")) writeJson(out + "/sweep.json", record);

  const int cores = std::max(1u, std::thread::hardware_concurrency());
  int jobs = args.jobs > 0 ? args.jobs : cores;
  jobs = std::max(1, std::min<int>(jobs, int(cases.size())));
  const int threads = args.threads > 0 ? args.threads : std::max(1, cores / jobs);

  if (args.emit_slurm || args.slurm) {
    const std::string script = writeSbatch(out, args, cases.size(), threads);
    std::printf("%s: %zu array tasks, %d thread(s) each\n", script.c_str(), cases.size(), threads);
    if (args.emit_slurm) return 0;
    std::fflush(stdout);
    const int rc = std::system(("sbatch --wait " + shellQuote(script)).c_str());
    if (rc != 0) std::fprintf(stderr, "warning: sbatch --wait returned %d; assembling what finished\n", rc);
  }

  const std::string exe = selfExe();
  std::vector<const SweepCase*> todo;
  if (args.case_index >= 0) {
    if (args.case_index >= int(cases.size()))
      throw InputError("--case " + std::to_string(args.case_index) + ": the sweep has " + std::to_string(cases.size()) +
                       " cases (0.." + std::to_string(cases.size() - 1) + ")");
    if (!caseDone(out, cases[args.case_index])) todo.push_back(&cases[args.case_index]);
  } else if (!args.slurm) {
    for (const auto& c : cases)
      if (!caseDone(out, c)) todo.push_back(&c);
    std::stable_sort(todo.begin(), todo.end(),
                     [&](const SweepCase* a, const SweepCase* b) { return facts[a->index].cost > facts[b->index].cost; });
  }
  const std::size_t already = args.case_index >= 0 ? 0 : cases.size() - todo.size();
  if (!todo.empty())
    std::fprintf(stderr, "sweep: %zu cases, %zu done before, %zu to run, %d at a time x %d thread(s)\n", cases.size(),
                 already, todo.size(), jobs, threads);
  using Clock = std::chrono::steady_clock;
  const auto t0 = Clock::now();
  std::map<pid_t, std::pair<const SweepCase*, Clock::time_point>> running;
  std::size_t next = 0, finished = 0;
  double cost_all = 0, cost_done = 0;
  for (const SweepCase* c : todo) cost_all += facts[c->index].cost + 1;
  int failures = 0;
  while (next < todo.size() || !running.empty()) {
    while (next < todo.size() && int(running.size()) < jobs) {
      const SweepCase* c = todo[next++];
      // A case interrupted earlier left a staging directory: its run starts again.
      fs::remove_all(out + "/cases/" + c->id + ".partial");
      running[startCase(exe, spec, *c, out, threads)] = {c, Clock::now()};
    }
    int wstatus = 0;
    const pid_t pid = waitpid(-1, &wstatus, 0);
    if (pid < 0) break;
    const auto it = running.find(pid);
    if (it == running.end()) continue;
    const auto [c, started] = it->second;
    running.erase(it);
    const int code = WIFEXITED(wstatus) ? WEXITSTATUS(wstatus) : 128 + (WIFSIGNALED(wstatus) ? WTERMSIG(wstatus) : 0);
    const double runtime = std::chrono::duration<double>(Clock::now() - started).count();
    writeStatus(out, *c, code, runtime);
    ++finished;
    failures += code != 0;
    std::string values;
    for (const auto& [k, v] : c->values) values += (values.empty() ? "" : " ") + k + "=" + v;
    std::string line;
    if (code == 0) {
      const json r = readJson(out + "/cases/" + c->id + "/report.json");
      char b[160];
      std::snprintf(b, sizeof b, "ATE %.2f mm, recall %.2f", jsonNumber(r, {"trajectory", "ate_rmse_m"}) * 1e3,
                    jsonNumber(r, {"defects", "recall"}));
      line = b;
    } else {
      line = "FAILED (exit " + std::to_string(code) + "): " + errorLine(out + "/logs/" + c->id + ".log");
    }
    // What is left, by the cases' estimated frames (plus one each for their fixed costs).
    cost_done += facts[c->index].cost + 1;
    const double elapsed = std::chrono::duration<double>(Clock::now() - t0).count();
    const double eta = elapsed / cost_done * std::max(0.0, cost_all - cost_done);
    std::fprintf(stderr, "sweep %zu/%zu %s (%s) in %s: %s%s\n", already + finished, cases.size(), c->id.c_str(),
                 values.c_str(), formatDuration(runtime).c_str(), line.c_str(),
                 finished < todo.size() ? (", about " + formatDuration(eta) + " left").c_str() : "");
    if (args.case_index < 0) {
      int d = 0, f = 0;
      assembleResults(out, spec, cases, facts, &d, &f);
    }
  }
  if (args.case_index >= 0) return failures ? 1 : 0;
  int done = 0, failed = 0;
  assembleResults(out, spec, cases, facts, &done, &failed);
  writeSweepReportHtml(out);
  std::printf("%s/results.csv, report.html: %d of %zu cases done, %d failed\n", out.c_str(), done, cases.size(), failed);
  if (done + failed < int(cases.size()))
    std::fprintf(stderr, "sweep: %zu cases did not run (see %s/logs/); run the sweep again to finish them\n",
                 cases.size() - done - failed, out.c_str());
  return done == int(cases.size()) ? 0 : 1;
}

}  // namespace scanbench
