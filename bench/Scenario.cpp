#include "bench/Scenario.hpp"

#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <filesystem>
#include <functional>
#include <random>
#include <set>
#include <tuple>
#include <sstream>

#include "bench/RegistrationBias.hpp"
#include "core/Error.hpp"

namespace scanbench {

namespace {

constexpr double kDefaultFps = 2.0;  ///< cameras.fps: the thesis's rail rig

std::vector<std::string> splitKey(const std::string& key) {
  std::vector<std::string> parts;
  std::stringstream ss(key);
  std::string p;
  while (std::getline(ss, p, '.')) parts.push_back(p);
  return parts;
}

/// Typed, range-checked access to a scenario tree that remembers which keys were read, so that
/// every key left over can be reported as unknown.
class Reader {
 public:
  /// `prefix` names where `root` sits in the file (e.g. "defects.potholes[2]."), for messages.
  Reader(std::string file, YAML::Node root, std::string prefix = "")
      : file_(std::move(file)), root_(std::move(root)), prefix_(std::move(prefix)) {}

  YAML::Node find(const std::string& key) {
    known_.insert(key);
    YAML::Node n = YAML::Clone(root_);
    for (const auto& part : splitKey(key)) {
      if (!n.IsMap()) return YAML::Node();
      n = n[part];
      if (!n) return YAML::Node();
    }
    return n;
  }

  template <typename T>
  T get(const std::string& key, T fallback) {
    const YAML::Node n = find(key);
    if (!n || n.IsNull()) return fallback;
    try {
      return n.as<T>();
    } catch (const YAML::Exception&) {
      fail(key, "expected " + typeName<T>() + ", got '" + scalarText(n) + "'");
    }
  }

  double number(const std::string& key, double fallback, double lo, double hi,
                bool lo_open = false) {
    const double v = get<double>(key, fallback);
    if (!(lo_open ? v > lo : v >= lo) || !(v <= hi)) {
      std::ostringstream e;
      e << "value " << v << " out of range, expected " << (lo_open ? "(" : "[") << lo << ", "
        << hi << "]";
      fail(key, e.str());
    }
    return v;
  }

  int integer(const std::string& key, int fallback, int lo, int hi) {
    const int v = get<int>(key, fallback);
    if (v < lo || v > hi)
      fail(key, "value " + std::to_string(v) + " out of range, expected " + std::to_string(lo) +
                    ".." + std::to_string(hi));
    return v;
  }

  std::string choice(const std::string& key, const std::string& fallback,
                     const std::vector<std::string>& allowed) {
    const std::string v = get<std::string>(key, fallback);
    for (const auto& a : allowed)
      if (v == a) return v;
    std::string list;
    for (const auto& a : allowed) list += (list.empty() ? "" : ", ") + a;
    fail(key, "'" + v + "' is not one of: " + list);
  }

  /// A [smallest, largest] pair within [lo, hi] (`what` names the unit in messages).
  std::pair<double, double> interval(const std::string& key, std::pair<double, double> fallback, double lo,
                                     double hi, const std::string& what) {
    const YAML::Node n = find(key);
    if (!n || n.IsNull()) return fallback;
    std::ostringstream expected;
    expected << "expected [smallest, largest] " << what << " with " << lo << " <= smallest <= largest <= " << hi;
    if (!n.IsSequence() || n.size() != 2) fail(key, expected.str());
    std::pair<double, double> v;
    try {
      v = {n[0].as<double>(), n[1].as<double>()};
    } catch (const YAML::Exception&) {
      fail(key, expected.str());
    }
    if (!(v.first >= lo && v.second >= v.first && v.second <= hi)) fail(key, expected.str());
    return v;
  }

  /// A number that must be given, in [lo, hi].
  double required(const std::string& key, double lo, double hi) {
    const YAML::Node n = find(key);
    if (!n || n.IsNull()) {
      std::ostringstream e;
      e << "missing, expected a number in [" << lo << ", " << hi << "]";
      fail(key, e.str());
    }
    return number(key, 0.0, lo, hi);
  }

  /// A string or a list of strings (none: empty).
  std::vector<std::string> strings(const std::string& key) {
    const YAML::Node n = find(key);
    if (!n || n.IsNull()) return {};
    std::vector<std::string> v;
    try {
      if (n.IsScalar()) return {n.as<std::string>()};
      if (!n.IsSequence()) fail(key, "expected a string or a list of strings, got a map");
      for (const auto& e : n) {
        if (!e.IsScalar()) fail(key, "expected a string or a list of strings");
        v.push_back(e.as<std::string>());
      }
    } catch (const YAML::Exception&) {
      fail(key, "expected a string or a list of strings");
    }
    return v;
  }

  [[noreturn]] void fail(const std::string& key, const std::string& what) const {
    throw InputError(file_ + ": key '" + prefix_ + key + "': " + what);
  }

  /// Throws for the first key of the tree that no accessor asked for.
  void rejectUnknown() const { walk(root_, ""); }

  const std::string& file() const { return file_; }

 private:
  template <typename T>
  static std::string typeName() {
    if (std::is_same_v<T, bool>) return "true or false";
    if (std::is_integral_v<T>) return "an integer";
    if (std::is_floating_point_v<T>) return "a number";
    return "a string";
  }
  static std::string scalarText(const YAML::Node& n) {
    if (n.IsScalar()) return n.Scalar();
    return n.IsSequence() ? "a list" : "a map";
  }
  void walk(const YAML::Node& n, const std::string& prefix) const {
    if (!prefix.empty() && known_.count(prefix)) return;  // read as a whole
    if (n.IsMap()) {
      for (const auto& kv : n) {
        const std::string key = (prefix.empty() ? "" : prefix + ".") + kv.first.as<std::string>();
        walk(kv.second, key);
      }
      return;
    }
    std::string siblings;
    const std::string parent = prefix.substr(0, prefix.rfind('.') == std::string::npos ? 0 : prefix.rfind('.'));
    for (const auto& k : known_) {
      const auto dot = k.rfind('.');
      const std::string kp = dot == std::string::npos ? "" : k.substr(0, dot);
      if (kp == parent) siblings += (siblings.empty() ? "" : ", ") + k.substr(dot == std::string::npos ? 0 : dot + 1);
    }
    throw InputError(file_ + ": unknown key '" + prefix_ + prefix + "'" +
                     (siblings.empty() ? "" : " (known here: " + siblings + ")"));
  }

  std::string file_;
  YAML::Node root_;
  std::string prefix_;
  std::set<std::string> known_;
};

void applySet(YAML::Node& root, const std::string& assignment, const std::string& file) {
  const auto eq = assignment.find('=');
  if (eq == std::string::npos || eq == 0)
    throw InputError("--set '" + assignment + "': expected key=value");
  std::string key = assignment.substr(0, eq);
  YAML::Node value;
  try {
    value = YAML::Load(assignment.substr(eq + 1));
  } catch (const YAML::Exception& e) {
    throw InputError("--set " + key + ": value is not valid YAML (" + e.msg + ")");
  }
  // One camera's frame rate, `cameras[i].fps`: entry i of the list `cameras.fps` (made from
  // the every-camera rate if it is one number).
  if (key.rfind("cameras[", 0) == 0) {
    const auto close = key.find(']');
    int camera = -1;
    const std::string index = close == std::string::npos ? "" : key.substr(8, close - 8);
    if (!index.empty() && index.size() < 4 && std::all_of(index.begin(), index.end(), [](char ch) { return ch >= '0' && ch <= '9'; }))
      camera = std::stoi(index);
    if (close == std::string::npos || key.substr(close) != "].fps" || camera < 0)
      throw InputError(file + ": --set " + key + ": expected cameras[i].fps (the frame rate is the one key set per camera)");
    if (camera >= static_cast<int>(kRigCameraCount))
      throw InputError(file + ": --set " + key + ": the rig has " + std::to_string(kRigCameraCount) + " cameras (0.." +
                       std::to_string(kRigCameraCount - 1) + ")");
    YAML::Node cameras = root["cameras"];
    if (cameras && !cameras.IsMap() && !cameras.IsNull())
      throw InputError(file + ": --set " + key + ": 'cameras' is not a map");
    YAML::Node fps = cameras["fps"];
    if (!fps || !fps.IsSequence()) {
      const YAML::Node every = fps && !fps.IsNull() ? YAML::Clone(fps) : YAML::Node(kDefaultFps);
      YAML::Node list(YAML::NodeType::Sequence);
      for (std::size_t c = 0; c < kRigCameraCount; ++c) list.push_back(YAML::Clone(every));
      cameras["fps"] = list;
      fps = cameras["fps"];
    }
    if (camera >= static_cast<int>(fps.size()))
      throw InputError(file + ": --set " + key + ": cameras.fps lists " + std::to_string(fps.size()) + " cameras");
    fps[camera] = value;
    return;
  }
  const auto parts = splitKey(key);
  std::vector<YAML::Node> chain = {root};
  for (std::size_t i = 0; i + 1 < parts.size(); ++i) {
    YAML::Node child = chain.back()[parts[i]];
    if (child && !child.IsMap() && !child.IsNull())
      throw InputError(file + ": --set " + key + ": '" + parts[i] + "' is not a map");
    chain.push_back(child);
  }
  chain.back()[parts.back()] = value;
}

}  // namespace

RailWorldOptions Scenario::inspectionWorld() const {
  RailWorldOptions w = world;
  w.raised_spikes = raised_spikes;
  w.missing_spikes = missing_spikes;
  w.railhead_objects = railhead_objects;
  w.gauge_objects = gauge_objects;
  w.vegetation = vegetation;
  w.missing_bolts = missing_bolts;
  w.gauge_widening = gauge_widening;
  return w;
}

SimulationOptions Scenario::surveySimulation() const {
  SimulationOptions s = simulation;
  s.noise_seed = (noise_seed ? noise_seed : seed) * 2 + 1;
  return s;
}

SimulationOptions Scenario::inspectionSimulation() const {
  SimulationOptions s = simulation;
  s.noise_seed = (noise_seed ? noise_seed : seed) * 2 + 2;
  s.cart.start_x_m += inspection_start_offset_m;
  s.trailer.start_x_m += inspection_start_offset_m;
  return s;
}

Scenario loadScenario(const std::string& path, const std::vector<std::string>& sets) {
  if (!std::filesystem::exists(path)) throw InputError(path + ": scenario file not found");
  YAML::Node root;
  try {
    root = YAML::LoadFile(path);
  } catch (const YAML::ParserException& e) {
    throw InputError(path + ":" + std::to_string(e.mark.line + 1) + ":" +
                     std::to_string(e.mark.column + 1) + ": malformed YAML: " + e.msg);
  } catch (const YAML::Exception& e) {
    throw InputError(path + ": cannot read scenario: " + e.msg);
  }
  if (root.IsNull()) root = YAML::Node(YAML::NodeType::Map);
  if (!root.IsMap()) throw InputError(path + ": a scenario must be a YAML map of keys");
  for (const auto& s : sets) applySet(root, s, path);

  Reader r(path, root);
  Scenario sc;
  sc.path = path;
  sc.name = std::filesystem::path(path).stem().string();
  sc.seed = r.get<std::uint64_t>("seed", 1);

  // World.
  sc.world_type = r.choice("world.type", "rail", {"rail", "road"});
  RailWorldOptions& w = sc.world;  // defaults are RailWorldOptions' own
  w.seed = sc.seed;
  w.length_m = r.number("world.length_m", w.length_m, 2.0, 2000.0);
  w.section = r.choice("world.rail_section", w.section, {"115RE", "136RE"});
  w.gauge_m = r.number("world.gauge_mm", w.gauge_m * 1e3, 1000.0, 1700.0) * 1e-3;
  w.tie_spacing_m = r.number("world.tie_spacing_in", w.tie_spacing_m / 0.0254, 18.0, 30.0) * 0.0254;
  w.first_joint_x_m = r.number("world.first_joint_x_m", w.first_joint_x_m, 0.0, 2000.0);
  w.joint_bars = r.get<bool>("world.joint_bars", w.joint_bars);
  w.joint_bar_in = r.integer("world.joint_bar_in", w.joint_bar_in, 24, 36);
  w.joint_dip_m = r.number("world.joint_dip_mm", w.joint_dip_m * 1e3, 0.0, 10.0) * 1e-3;
  w.joint_dip_length_m = r.number("world.joint_dip_length_m", w.joint_dip_length_m, 0.1, 2.0);
  if (w.joint_bar_in != 24 && w.joint_bar_in != 36)
    r.fail("world.joint_bar_in", "expected 24 (4 bolts) or 36 (6 bolts)");
  w.rail_cant_n = r.number("world.rail_cant_n", w.rail_cant_n, 0.0, 100.0);
  if (w.rail_cant_n > 0 && w.rail_cant_n < 10)
    r.fail("world.rail_cant_n", "expected 0 (upright) or N in [10, 100] for a 1:N cant");
  w.grass_tufts_per_m2 = r.number("world.grass_tufts_per_m2", w.grass_tufts_per_m2, 0.0, 200.0);
  const auto gradation = r.interval("world.ballast_gradation_in", {w.stone_min_m / 0.0254, w.stone_max_m / 0.0254},
                                    0.2, 6.0, "stone size in inches");
  w.stone_min_m = gradation.first * 0.0254;
  w.stone_max_m = gradation.second * 0.0254;
  w.ballast_stones_per_m2 = r.number("world.ballast_stones_per_m2", w.ballast_stones_per_m2, 0.0, 5000.0);

  RoadWorldOptions& road = sc.road;  // read for either type, used for roads
  road.seed = sc.seed;
  road.length_m = w.length_m;
  road.width_m = r.number("world.lane_width_m", road.width_m, 1.0, 10.0);
  road.iso_class = r.choice("world.iso_class", road.iso_class, {"A", "B", "C", "D", "E", "F", "G", "H"});
  road.macrotexture_mm = r.number("world.macrotexture_mm", road.macrotexture_mm, 0.0, 10.0);
  road.wheel_track_m = r.number("world.wheel_track_m", road.wheel_track_m, 0.5, road.width_m - 0.1);
  road.markings = r.get<bool>("world.lane_markings", road.markings);
  road.transverse_spread_deg = r.number("world.transverse_spread_deg", road.transverse_spread_deg, 0.0, 80.0);

  // Vehicle, cameras, sensor.
  SimulationOptions& sim = sc.simulation;
  const bool road_run = sc.world_type == "road";
  sim.cart.speed_mps = r.number("vehicle.speed_mps", road_run ? 0.4 : 0.1, 0.0, 5.0, true);
  sim.cart.start_x_m = r.number("vehicle.start_x_m", road_run ? 1.0 : 0.6, 0.0, 2000.0);
  // A speed profile: knots [t_s, speed_mps] from t = 0, in place of the ramp to the cruise speed.
  if (const YAML::Node n = r.find("vehicle.speed_profile"); n && !n.IsNull()) {
    const std::string expected = "expected a list of [t_s, speed_mps] knots from t = 0, times increasing, speeds in [0, 5]";
    if (!n.IsSequence() || n.size() == 0) r.fail("vehicle.speed_profile", expected);
    SpeedKnots knots;
    for (std::size_t i = 0; i < n.size(); ++i) {
      if (!n[i].IsSequence() || n[i].size() != 2) r.fail("vehicle.speed_profile", expected);
      try {
        knots.push_back({n[i][0].as<double>(), n[i][1].as<double>()});
      } catch (const YAML::Exception&) {
        r.fail("vehicle.speed_profile", expected);
      }
      if (knots.back()[1] > 5.0) r.fail("vehicle.speed_profile", expected);
    }
    try {
      sim.cart.speed_mps = SpeedProfile(knots).maxSpeed();
    } catch (const std::invalid_argument& e) {
      r.fail("vehicle.speed_profile", std::string(e.what()).substr(std::string("speed profile: ").size()));
    }
    sim.cart.speed_profile = knots;
  }
  // The road trailer (world.type road): the same speed and start, its own build.
  RoadTrailerOptions& tr = sim.trailer;
  tr.speed_mps = sim.cart.speed_mps;
  tr.speed_profile = sim.cart.speed_profile;
  tr.start_x_m = sim.cart.start_x_m;
  tr.lateral_y_m = r.number("vehicle.lateral_y_m", tr.lateral_y_m, -1.0, 1.0);
  tr.track_m = r.number("vehicle.track_m", road.wheel_track_m, 0.5, 3.0);
  tr.wheel_radius_m = r.number("vehicle.wheel_radius_m", road_run ? tr.wheel_radius_m : sim.cart.wheel_radius_m,
                               0.05, 0.5);
  sim.cart.wheel_radius_m = tr.wheel_radius_m;
  tr.body_mass_kg = r.number("vehicle.body_mass_kg", road_run ? tr.body_mass_kg : sim.cart.body_mass_kg, 1.0, 1000.0);
  sim.cart.body_mass_kg = tr.body_mass_kg;
  tr.spring_n_per_m = r.number("vehicle.spring_n_per_m", tr.spring_n_per_m, 100.0, 1e6);
  tr.damper_ns_per_m = r.number("vehicle.damper_ns_per_m", tr.damper_ns_per_m, 0.0, 1e5);
  tr.hitch_length_m = r.number("vehicle.hitch_length_m", tr.hitch_length_m, 0.5, 5.0);
  tr.hitch_height_m = r.number("vehicle.hitch_height_m", tr.hitch_height_m, 0.15, 1.4);
  tr.tyre_timeconst_s = r.number("vehicle.tyre_timeconst_s", tr.tyre_timeconst_s, 0.002, 0.1);
  sim.cart.contact_timeconst_s = r.number("vehicle.contact_timeconst_s", sim.cart.contact_timeconst_s, 0.004, 0.1);
  sim.cart.servo_gain = r.number("vehicle.servo_gain", sim.cart.servo_gain, 0.0, 1000.0, true);
  tr.tyre_dampratio = r.number("vehicle.tyre_dampratio", tr.tyre_dampratio, 0.0, 2.0, true);
  tr.hfield_cell_m = r.number("vehicle.hfield_cell_m", tr.hfield_cell_m, 0.005, 0.2);
  if (std::string e; road_run && !tr.IsValid(&e)) r.fail("vehicle", e);
  if (std::string e; !road_run && !sim.cart.IsValid(&e)) r.fail("vehicle", e);
  sc.inspection_start_offset_m = r.number("vehicle.inspection_start_offset_m", 0.03, -0.1, 0.1);
  ImuOptions& imu = sim.imu;
  imu.rate_hz = r.number("vehicle.imu_rate_hz", imu.rate_hz, 10.0, 2000.0);
  imu.gyro_noise_density = r.number("vehicle.gyro_noise_density", imu.gyro_noise_density, 0.0, 1.0);
  imu.gyro_bias_sigma = r.number("vehicle.gyro_bias_sigma", imu.gyro_bias_sigma, 0.0, 1.0);
  imu.gyro_bias_walk = r.number("vehicle.gyro_bias_walk", imu.gyro_bias_walk, 0.0, 1.0);
  imu.accel_noise_density = r.number("vehicle.accel_noise_density", imu.accel_noise_density, 0.0, 10.0);
  imu.accel_bias_sigma = r.number("vehicle.accel_bias_sigma", imu.accel_bias_sigma, 0.0, 10.0);
  imu.accel_bias_walk = r.number("vehicle.accel_bias_walk", imu.accel_bias_walk, 0.0, 10.0);
  OdometryOptions& odo = sim.odometry;
  odo.rate_hz = r.number("vehicle.odometry_rate_hz", odo.rate_hz, 1.0, 2000.0);
  odo.counts_per_rev = r.integer("vehicle.encoder_counts_per_rev", odo.counts_per_rev, 1, 1 << 20);
  odo.wheel_radius_error = r.number("vehicle.wheel_radius_error", odo.wheel_radius_error, -0.19, 0.19);
  // One rate for every camera, or a list of one per camera (`--set cameras[i].fps=F`).
  if (const YAML::Node rates = r.find("cameras.fps"); rates && rates.IsSequence()) {
    if (rates.size() != kRigCameraCount)
      r.fail("cameras.fps", "a list needs one rate per camera (" + std::to_string(kRigCameraCount) + "), got " +
                                std::to_string(rates.size()));
    for (std::size_t c = 0; c < rates.size(); ++c) {
      double f = 0;
      try {
        f = rates[c].as<double>();
      } catch (const YAML::Exception&) {
        r.fail("cameras.fps", "entry " + std::to_string(c) + ": expected a number");
      }
      if (!(f > 0 && f <= 30)) r.fail("cameras.fps", "entry " + std::to_string(c) + ": " + std::to_string(f) + " out of range, expected (0, 30]");
      sim.camera_fps.push_back(f);
    }
    sim.fps = *std::max_element(sim.camera_fps.begin(), sim.camera_fps.end());
    // One rate after all: the every-camera case.
    if (std::all_of(sim.camera_fps.begin(), sim.camera_fps.end(), [&](double f) { return f == sim.fps; }))
      sim.camera_fps.clear();
  } else {
    sim.fps = r.number("cameras.fps", kDefaultFps, 0.0, 30.0, true);
  }
  sim.rig.distance_m = r.number("cameras.distance_m", 0.6, 0.5, 1.5);
  sim.rig.angle_deg = r.number("cameras.angle_deg", 30.0, 0.0, 60.0);
  sim.rig.layout = r.choice("cameras.layout", "per_rail", {"per_rail", "both_sides"}) == "per_rail"
                       ? RailRigLayout::kPerRail
                       : RailRigLayout::kBothSides;
  // Camera mounts: rigid, or compliant (each camera on sprung, damped hinges).
  MountOptions mount;
  mount.compliant = r.get<bool>("cameras.mount_compliant", mount.compliant);
  mount.frequency_hz = r.number("cameras.mount_frequency_hz", mount.frequency_hz, 2.0, 200.0);
  mount.damping_ratio = r.number("cameras.mount_damping_ratio", mount.damping_ratio, 0.0, 2.0, true);
  mount.camera_mass_kg = r.number("cameras.mass_kg", mount.camera_mass_kg, 0.0, 20.0, true);
  sim.cart.mount = sim.trailer.mount = mount;
  // The road rig: two cameras looking straight down, one over each wheel path.
  sim.road_rig.height_m = r.number("cameras.height_m", sim.road_rig.height_m, 0.5, 3.0);
  sim.road_rig.spacing_m = r.number("cameras.spacing_m", road.wheel_track_m, 0.0, 3.0);
  sim.road_rig.ahead_m = r.number("cameras.ahead_m", sim.road_rig.ahead_m, -2.0, 3.0);
  KinectV2Options& k = sim.sensor;
  k.noise = r.get<bool>("sensor.noise", true);
  k.noise_a0_mm = r.number("sensor.noise_a0_mm", 1.5, -10.0, 10.0);
  k.noise_a1_mm = r.number("sensor.noise_a1_mm", -0.5, -10.0, 10.0);
  k.noise_a2_mm = r.number("sensor.noise_a2_mm", 0.3, -10.0, 10.0);
  k.noise_a3_mm = r.number("sensor.noise_a3_mm", 0.1, -10.0, 10.0);
  k.model = r.choice("sensor.model", k.model, {"tof", "gaussian"});
  sc.noise_seed = r.get<std::uint64_t>("sensor.noise_seed", 0);
  k.edge_subrays = r.get<bool>("sensor.edge_subrays", k.edge_subrays);
  k.edge_filter = r.get<bool>("sensor.edge_filter", k.edge_filter);
  k.reference_nir = r.number("sensor.reference_nir", k.reference_nir, 0.0, 1.0, true);
  k.min_amplitude = r.number("sensor.min_amplitude", k.min_amplitude, 0.0, 10.0);
  k.saturation_amplitude = r.number("sensor.saturation_amplitude", k.saturation_amplitude, 0.0, 1000.0, true);
  if (k.saturation_amplitude <= k.min_amplitude)
    r.fail("sensor.saturation_amplitude", "must exceed sensor.min_amplitude");
  k.specular_gain = r.number("sensor.specular_gain", k.specular_gain, 0.0, 1000.0);
  k.subframe_interval_ms = r.number("sensor.subframe_interval_ms", k.subframe_interval_ms, 0.0, 30.0);
  k.depth_stamp = r.choice("sensor.depth_stamp", k.depth_stamp, {"first_capture", "depth"});
  k.max_unwrap_residual_m = r.number("sensor.max_unwrap_residual_m", k.max_unwrap_residual_m, 0.0, 1.0, true);
  k.min_range_m = r.number("sensor.min_range_m", 0.5, 0.1, 10.0);
  k.max_range_m = r.number("sensor.max_range_m", 4.5, 0.2, 10.0);
  if (k.max_range_m <= k.min_range_m) r.fail("sensor.max_range_m", "must exceed sensor.min_range_m");
  // Lens models: the depth camera's factory intrinsics and Brown distortion by default.
  PinholeCamera& K = k.intrinsics;
  // Another size models another depth camera (a 640x480 structured-light unit, say); the
  // principal point defaults to the new image's centre.
  const int width = r.integer("sensor.width", K.width, 64, 2048), height = r.integer("sensor.height", K.height, 64, 2048);
  if (width != K.width || height != K.height) {
    K.cx = K.cx * (width - 1.0) / (K.width - 1.0);
    K.cy = K.cy * (height - 1.0) / (K.height - 1.0);
    K.width = width, K.height = height;
  }
  K.fx = r.number("sensor.fx", K.fx, 100.0, 2000.0);
  K.fy = r.number("sensor.fy", K.fy, 100.0, 2000.0);
  K.cx = r.number("sensor.cx", K.cx, 0.0, K.width - 1.0);
  K.cy = r.number("sensor.cy", K.cy, 0.0, K.height - 1.0);
  K.k1 = r.number("sensor.k1", K.k1, -2.0, 2.0);
  K.k2 = r.number("sensor.k2", K.k2, -2.0, 2.0);
  K.k3 = r.number("sensor.k3", K.k3, -2.0, 2.0);
  K.p1 = r.number("sensor.p1", K.p1, -0.1, 0.1);
  K.p2 = r.number("sensor.p2", K.p2, -0.1, 0.1);
  if (std::string e; !K.IsValid(&e)) r.fail("sensor.k1", e);
  KinectColorOptions& color = k.color;
  color.enabled = r.get<bool>("sensor.color", color.enabled);
  // 1 is the camera's 1920 x 1080; 0.5 is 960 x 540 (kinect2_bridge's qhd), fewer pixels to render.
  const double color_scale = r.number("sensor.color_scale", 1.0, 0.1, 1.0);
  color.intrinsics.width = static_cast<int>(std::lround(color.intrinsics.width * color_scale));
  color.intrinsics.height = static_cast<int>(std::lround(color.intrinsics.height * color_scale));
  color.intrinsics.fx *= color_scale;
  color.intrinsics.fy *= color_scale;
  color.intrinsics.cx = (color.intrinsics.cx + 0.5) * color_scale - 0.5;
  color.intrinsics.cy = (color.intrinsics.cy + 0.5) * color_scale - 0.5;
  color.exposure_ms = r.number("sensor.color_exposure_ms", color.exposure_ms, 0.0, 100.0);
  // Within the reader's 20 ms association of color to depth (less the stamps' jitter).
  color.delay_ms = r.number("sensor.color_delay_ms", color.delay_ms, -16.0, 16.0);
  color.noise_dn = r.number("sensor.color_noise_dn", color.noise_dn, 0.0, 50.0);
  color.offset_m.x() = r.number("sensor.color_offset_x_m", color.offset_m.x(), -0.5, 0.5);
  color.offset_m.y() = r.number("sensor.color_offset_y_m", color.offset_m.y(), -0.5, 0.5);
  color.offset_m.z() = r.number("sensor.color_offset_z_m", color.offset_m.z(), -0.5, 0.5);
  k.motion_replane_m = r.number("sensor.motion_replane_m", k.motion_replane_m, 0.0, 0.05);
  k.bilateral_filter = r.get<bool>("sensor.bilateral_filter", k.bilateral_filter);
  k.bilateral_sigma_m = r.number("sensor.bilateral_sigma_m", k.bilateral_sigma_m, 0.0, 0.1, true);
  k.multipath = r.get<bool>("sensor.multipath", k.multipath);
  k.multipath_samples = r.integer("sensor.multipath_samples", k.multipath_samples, 1, 64);
  k.ambient_nir = r.number("sensor.ambient_nir", k.ambient_nir, 0.0, 1000.0);
  k.range_offset_mm = r.number("sensor.range_offset_mm", k.range_offset_mm, -100.0, 100.0);
  k.wiggling_amplitude_mm = r.number("sensor.wiggling_amplitude_mm", k.wiggling_amplitude_mm, 0.0, 100.0);
  k.wiggling_period_m = r.number("sensor.wiggling_period_m", k.wiggling_period_m, 0.0, 20.0, true);
  k.temperature_drift_mm = r.number("sensor.temperature_drift_mm", k.temperature_drift_mm, -100.0, 100.0);
  k.warmup_tau_s = r.number("sensor.warmup_tau_s", k.warmup_tau_s, 0.0, 1e5, true);
  k.powered_on_s = r.number("sensor.powered_on_s", k.powered_on_s, 0.0, 1e6);
  k.interference = r.get<bool>("sensor.interference", k.interference);
  k.interference_coherence = r.number("sensor.interference_coherence", k.interference_coherence, 0.0, 1.0);
  sim.capture_offset_s = 1e-3 * r.number("cameras.capture_offset_ms", 0.0, -1000.0, 1000.0);
  sim.clock_offset_s = 1e-3 * r.number("cameras.clock_offset_ms", 0.0, -1e6, 1e6);
  sim.clock_jitter_s = 1e-3 * r.number("cameras.clock_jitter_ms", 0.0, 0.0, 2.0);
  sim.extrinsic_error_deg = r.number("cameras.extrinsic_error_deg", 0.0, 0.0, 10.0);
  sim.extrinsic_error_mm = r.number("cameras.extrinsic_error_mm", 0.0, 0.0, 100.0);
  sim.calibration_seed = sc.seed;
  sim.output.exr = r.get<bool>("output.exr", sim.output.exr);
  sim.output.color_format = r.choice("output.color_format", sim.output.color_format, {"jpg", "png"});
  sim.output.depth_scale = r.number("output.depth_scale", sim.output.depth_scale, 100.0, 10000.0);

  // Defects: explicit lists and/or random ones.
  const int tie_count = static_cast<int>(railTiePositions(w).size());
  auto parse_list = [&](const std::string& list_key, const std::vector<std::string>& fields,
                        const std::function<void(Reader&, const std::string&)>& parse_item) {
    const YAML::Node list = r.find(list_key);
    if (!list || list.IsNull()) return;
    if (!list.IsSequence()) r.fail(list_key, "expected a list");
    std::string known;
    for (const auto& f : fields) known += (known.empty() ? "" : ", ") + f;
    for (std::size_t i = 0; i < list.size(); ++i) {
      const std::string key = list_key + "[" + std::to_string(i) + "]";
      const YAML::Node e = list[i];
      if (!e.IsMap()) r.fail(key, "expected a map {" + known + "}");
      Reader item(path, e, key + ".");
      parse_item(item, key);
      item.rejectUnknown();
    }
  };
  auto parse_rail = [](Reader& item, const std::string& fallback) {
    return item.choice("rail", fallback, {"left", "right"}) == "left" ? 0 : 1;
  };
  auto parse_spike = [&](Reader& item) {
    SpikeRef s;
    s.tie = item.get<int>("tie", -1);
    if (s.tie < 0 || s.tie >= tie_count)
      item.fail("tie", "expected a tie index 0.." + std::to_string(tie_count - 1) +
                           " (this track has " + std::to_string(tie_count) + " ties)");
    s.rail = parse_rail(item, "left");
    const std::string spike = item.choice("spike", "0", {"0", "gauge", "1", "field"});
    s.spike = spike == "0" || spike == "gauge" ? 0 : 1;
    return s;
  };
  // Alignment: grade and curves (stations along the centreline).
  w.alignment.grade_percent = r.number("world.grade_percent", 0.0, -6.0, 6.0);
  parse_list("world.curves", {"start_m", "spiral_m", "length_m", "radius_m", "superelevation_mm"},
             [&](Reader& item, const std::string& key) {
               CurveSpec c;
               c.start_m = item.required("start_m", 0.0, w.length_m);
               c.spiral_m = item.number("spiral_m", 0.0, 0.0, w.length_m);
               c.length_m = item.required("length_m", 0.0, w.length_m);
               c.radius_m = item.required("radius_m", -1e5, 1e5);
               if (std::abs(c.radius_m) < 10.0)
                 item.fail("radius_m", "expected |radius| >= 10 m (positive curves to the left)");
               c.superelevation_mm = item.number("superelevation_mm", 0.0, 0.0, 200.0);
               w.alignment.curves.push_back(c);
               std::string error;
               if (!w.alignment.IsValid(w.length_m, &error))
                 r.fail(key, error.substr(error.find(':') + 2));
             });
  parse_list("defects.vegetation", {"x_m", "y_m", "height_mm"},
             [&](Reader& item, const std::string& key) {
               VegetationSpec v;
               v.x_m = item.required("x_m", 0.0, w.length_m);
               v.y_m = item.number("y_m", 0.0, -2.0, 2.0);
               v.height_mm = item.number("height_mm", 100.0, 10.0, 1000.0);
               sc.vegetation.push_back(v);
             });
  parse_list("defects.potholes", {"x_m", "y_m", "diameter_m", "depth_mm"},
             [&](Reader& item, const std::string& key) {
               PotholeSpec p;
               p.x_m = item.required("x_m", 0.0, w.length_m);
               p.y_m = item.number("y_m", 0.0, -road.width_m / 2, road.width_m / 2);
               p.diameter_m = item.number("diameter_m", 0.4, 0.15, 1.0);
               p.depth_mm = item.number("depth_mm", 50.0, 25.0, 100.0);
               road.potholes.push_back(p);
             });
  parse_list("defects.cracks", {"type", "x_m", "y_m", "length_m", "width_mm", "depth_mm"},
             [&](Reader& item, const std::string& key) {
               CrackSpec c;
               c.type = item.choice("type", c.type, {"longitudinal", "transverse", "alligator"});
               c.x_m = item.required("x_m", 0.0, w.length_m);
               c.y_m = item.number("y_m", 0.0, -road.width_m / 2, road.width_m / 2);
               c.length_m = item.number("length_m", c.length_m, 0.1, 50.0);
               c.width_mm = item.number("width_mm", c.width_mm, 1.0, 20.0);
               c.depth_mm = item.number("depth_mm", c.depth_mm, 1.0, 100.0);
               road.cracks.push_back(c);
             });
  parse_list("defects.gravel", {"x_m", "y_m", "radius_m", "stones_per_m2", "size_mm"},
             [&](Reader& item, const std::string& key) {
               GravelSpec gr;
               gr.x_m = item.required("x_m", 0.0, w.length_m);
               gr.y_m = item.number("y_m", 0.0, -road.width_m / 2, road.width_m / 2);
               gr.radius_m = item.number("radius_m", gr.radius_m, 0.05, 2.0);
               gr.stones_per_m2 = item.number("stones_per_m2", gr.stones_per_m2, 1.0, 20000.0);
               std::tie(gr.size_min_mm, gr.size_max_mm) =
                   item.interval("size_mm", {gr.size_min_mm, gr.size_max_mm}, 2.0, 60.0, "stone size in mm");
               road.gravel.push_back(gr);
             });
  parse_list("defects.patches", {"x_m", "y_m", "length_m", "width_m", "height_mm"},
             [&](Reader& item, const std::string& key) {
               PatchSpec pa;
               pa.x_m = item.required("x_m", 0.0, w.length_m);
               pa.y_m = item.number("y_m", 0.0, -road.width_m / 2, road.width_m / 2);
               pa.length_m = item.number("length_m", pa.length_m, 0.1, 20.0);
               pa.width_m = item.number("width_m", pa.width_m, 0.1, road.width_m);
               pa.height_mm = item.number("height_mm", pa.height_mm, -30.0, 30.0);
               road.patches.push_back(pa);
             });
  parse_list("defects.gauge_widening", {"x_m", "length_m", "widening_mm", "rail"},
             [&](Reader& item, const std::string& key) {
               GaugeWideningSpec gw;
               gw.x_m = item.required("x_m", 0.0, w.length_m);
               gw.length_m = item.number("length_m", 2.0, 0.5, w.length_m - gw.x_m);
               gw.widening_mm = item.number("widening_mm", 10.0, 2.0, 50.0);
               gw.rail = parse_rail(item, "right");
               sc.gauge_widening.push_back(gw);
             });
  const int joint_count = static_cast<int>(railJointPositions(w).size());
  parse_list("defects.missing_bolts", {"joint", "rail", "bolt"},
             [&](Reader& item, const std::string& key) {
               BoltRef b;
               b.joint = item.get<int>("joint", -1);
               if (b.joint < 0 || b.joint >= joint_count)
                 item.fail("joint", "expected a joint index 0.." + std::to_string(joint_count - 1) +
                                        " (this track has " + std::to_string(joint_count) + " joints)");
               b.rail = parse_rail(item, "left");
               b.bolt = item.integer("bolt", 0, 0, w.joint_bar_in == 36 ? 5 : 3);
               sc.missing_bolts.push_back(b);
             });
  std::set<std::tuple<int, int, int>> spikes_used;
  auto claim = [&](const SpikeRef& s, const std::string& key) {
    if (!spikes_used.insert({s.tie, s.rail, s.spike}).second)
      r.fail(key, "the same spike is listed twice");
  };
  parse_list("defects.raised_spikes", {"tie", "rail", "spike", "height_mm"},
             [&](Reader& item, const std::string& key) {
               const SpikeRef ref = parse_spike(item);
               claim(ref, key);
               sc.raised_spikes.push_back(
                   {ref.tie, ref.rail, ref.spike, item.number("height_mm", 15.0, 0.0, 100.0, true)});
             });
  parse_list("defects.missing_spikes", {"tie", "rail", "spike"},
             [&](Reader& item, const std::string& key) {
               const SpikeRef ref = parse_spike(item);
               claim(ref, key);
               sc.missing_spikes.push_back(ref);
             });
  parse_list("defects.railhead_objects", {"x_m", "rail", "size_mm"},
             [&](Reader& item, const std::string& key) {
               RailheadObjectSpec o;
               o.x_m = item.required("x_m", 0.0, w.length_m);
               o.rail = parse_rail(item, "left");
               o.size_mm = item.number("size_mm", 40.0, 5.0, 200.0);
               sc.railhead_objects.push_back(o);
             });
  parse_list("defects.gauge_objects", {"x_m", "y_m", "size_mm"},
             [&](Reader& item, const std::string& key) {
               GaugeObjectSpec o;
               o.x_m = item.required("x_m", 0.0, w.length_m);
               o.y_m = item.number("y_m", 0.0, -(w.gauge_m / 2 - 0.05), w.gauge_m / 2 - 0.05);
               o.size_mm = item.number("size_mm", o.size_mm, 10.0, 300.0);
               sc.gauge_objects.push_back(o);
             });
  RandomDefectOptions rnd;
  rnd.count = r.integer("defects.random.count", 0, 0, 10000);
  rnd.seed = r.get<std::uint64_t>("defects.random.seed", sc.seed + 1000);
  const YAML::Node types = r.find("defects.random.types");
  if (types && !types.IsNull()) {
    if (!types.IsSequence()) r.fail("defects.random.types", "expected a list of defect types");
    rnd.types.clear();
    for (const auto& t : types) {
      const std::string name = t.as<std::string>();
      static const std::set<std::string> available = {"raised_spike", "missing_spike", "foreign_object",
                                                       "gauge_object", "vegetation", "missing_bolt",
                                                       "gauge_widening"};
      if (!available.count(name))
        r.fail("defects.random.types", "'" + name + "' is not a defect type (available: raised_spike, "
                                       "missing_spike, foreign_object, gauge_object, vegetation, "
                                       "missing_bolt, gauge_widening)");
      if (name == "missing_bolt" && (!w.joint_bars || joint_count == 0))
        r.fail("defects.random.types", "missing_bolt needs joint bars, and this track has no joint");
      rnd.types.push_back(name);
    }
  }
  std::tie(rnd.height_min_mm, rnd.height_max_mm) =
      r.interval("defects.random.height_mm", {rnd.height_min_mm, rnd.height_max_mm}, 0.1, 100.0, "raise in mm");
  std::tie(rnd.size_min_mm, rnd.size_max_mm) =
      r.interval("defects.random.size_mm", {rnd.size_min_mm, rnd.size_max_mm}, 10.0, 200.0, "object size in mm");
  if (rnd.count > 0) {
    // Random defects: the types take turns in the order given. Spikes are drawn distinct from
    // each other and from the listed ones; objects lie on a random railhead, weeds stand
    // anywhere on the ballast.
    std::vector<SpikeRef> taken;
    for (const auto& [tie, rail, spike] : spikes_used) taken.push_back({tie, rail, spike});
    int spike_defects = 0;
    for (int i = 0; i < rnd.count; ++i) {
      const std::string& type = rnd.types[i % rnd.types.size()];
      spike_defects += type == "raised_spike" || type == "missing_spike";
    }
    std::mt19937_64 heights(rnd.seed ^ 0x68656967687473ULL);  // "heights"
    std::mt19937_64 places(rnd.seed ^ 0x706c61636573ULL);     // "places"
    std::uniform_real_distribution<double> height(rnd.height_min_mm, rnd.height_max_mm),
        along(0.5, w.length_m - 0.5), across(-1.9, 1.9), size(rnd.size_min_mm, rnd.size_max_mm), weed(50.0, 200.0);
    std::uniform_int_distribution<int> side(0, 1);
    const auto picks = randomSpikes(spike_defects, rnd.seed, tie_count, taken);
    std::size_t next_pick = 0;
    for (int i = 0; i < rnd.count; ++i) {
      const std::string& type = rnd.types[i % rnd.types.size()];
      if (type == "raised_spike" || type == "missing_spike") {
        if (next_pick == picks.size()) continue;  // every spike of the track is taken
        const SpikeRef& p = picks[next_pick++];
        if (type == "raised_spike") sc.raised_spikes.push_back({p.tie, p.rail, p.spike, height(heights)});
        else sc.missing_spikes.push_back(p);
      } else if (type == "foreign_object") {
        const double x = along(places);
        sc.railhead_objects.push_back({x, side(places), size(places)});
      } else if (type == "gauge_object") {
        std::uniform_real_distribution<double> y(-(w.gauge_m / 2 - 0.1), w.gauge_m / 2 - 0.1);
        const double x = along(places), yy = y(places);
        sc.gauge_objects.push_back({x, yy, size(places)});
      } else if (type == "missing_bolt") {
        const int bolts = w.joint_bar_in == 36 ? 6 : 4;
        std::uniform_int_distribution<int> joint(0, joint_count - 1), bolt(0, bolts - 1);
        for (int attempt = 0; attempt < 100; ++attempt) {
          const BoltRef b{joint(places), side(places), bolt(places)};
          bool taken = false;
          for (const auto& m : sc.missing_bolts) taken |= m.joint == b.joint && m.rail == b.rail && m.bolt == b.bolt;
          if (taken) continue;
          sc.missing_bolts.push_back(b);
          break;
        }
      } else if (type == "gauge_widening") {
        // 1-3 m of one rail 5-25 mm out, apart from the other widenings of that rail.
        std::uniform_real_distribution<double> length(1.0, 3.0), mm(5.0, 25.0);
        for (int attempt = 0; attempt < 100; ++attempt) {
          const double len = std::min(length(places), w.length_m - 1.0);
          std::uniform_real_distribution<double> start(0.5, std::max(0.5, w.length_m - 0.5 - len));
          const GaugeWideningSpec gw{start(places), len, mm(places), side(places)};
          bool overlaps = false;
          for (const auto& o : sc.gauge_widening)
            overlaps |= o.rail == gw.rail && gw.x_m < o.x_m + o.length_m + 0.5 && o.x_m < gw.x_m + gw.length_m + 0.5;
          if (overlaps) continue;
          sc.gauge_widening.push_back(gw);
          break;
        }
      } else {
        const double x = along(places), y = across(places);
        sc.vegetation.push_back({x, y, weed(places)});
      }
    }
  }

  // Methods.
  sc.registration_method = r.choice("registration.method", "ours", registrationMethodNames());
  sc.pipeline.method = parseRegistrationMethod(sc.registration_method);
  sc.mapping_global = r.choice("mapping.global", "chain", {"chain", "posegraph"});
  sc.pipeline.pose_graph = sc.mapping_global == "posegraph";
  sc.pipeline.pose_graph_span = r.integer("mapping.posegraph_span", sc.pipeline.pose_graph_span, 1, 32);
  sc.pipeline.refine_extrinsics = r.get<bool>("mapping.refine_extrinsics", sc.pipeline.refine_extrinsics);
  ExtrinsicCalibrationOptions& ext = sc.pipeline.extrinsics;
  ext.gap = r.integer("mapping.extrinsic_gap", ext.gap, 1, 64);
  ext.refine.prior_rotation_deg = r.number("mapping.extrinsic_prior_deg", ext.refine.prior_rotation_deg, 0.01, 30.0);
  ext.refine.prior_translation_mm = r.number("mapping.extrinsic_prior_mm", ext.refine.prior_translation_mm, 0.1, 500.0);
  // The vehicle's motion off its heading, up: the rail cart's truth 0.7 mm/m, the trailer's 7.
  ext.refine.heading_vertical_sigma_mm_per_m = r.number("mapping.extrinsic_heading_vertical_sigma_mm_per_m",
                                                        sc.world_type == "road" ? 8.0 : 1.0, 0.0, 1000.0);
  sc.pipeline.skip_edge_blur_exponent =
      r.number("mapping.skip_edge_blur_exponent", sc.pipeline.skip_edge_blur_exponent, 0.0, 3.0);
  sc.pipeline.use_gravity = r.get<bool>("mapping.gravity", sc.pipeline.use_gravity);
  sc.pipeline.gravity_sigma_floor_mps2 =
      r.number("mapping.gravity_sigma_floor_mps2", sc.pipeline.gravity_sigma_floor_mps2, 1e-9, 10.0);
  sc.pipeline.graph.accel_bias_walk = r.number("mapping.accel_bias_walk", sc.pipeline.graph.accel_bias_walk, 0.0, 1.0);
  sc.pipeline.graph.edge_pitch_bias_sigma_rad =
      r.number("mapping.edge_pitch_bias_sigma_urad", sc.pipeline.graph.edge_pitch_bias_sigma_rad * 1e6, 0.0, 1e4) * 1e-6;
  sc.pipeline.use_gyro = r.get<bool>("mapping.gyro", sc.pipeline.use_gyro);
  sc.pipeline.gyro_noise_density = r.number("mapping.gyro_noise_density", sc.pipeline.gyro_noise_density, 1e-9, 1.0);
  sc.pipeline.graph.gyro_bias_walk = r.number("mapping.gyro_bias_walk", sc.pipeline.graph.gyro_bias_walk, 1e-12, 1.0);
  PhotometricOptions& photo = sc.pipeline.odometry.photometric;
  photo.weight_m = r.number("registration.photometric_weight_mm", photo.weight_m * 1e3, 0.0, 1000.0) * 1e-3;
  photo.only_when_degenerate = !r.get<bool>("registration.photometric_always", !photo.only_when_degenerate);
  sc.pipeline.lamp_shading_frames =
      std::size_t(r.integer("registration.lamp_shading_frames", int(sc.pipeline.lamp_shading_frames), 0, 1000000));
  photo.highpass_radius_px = r.integer("registration.photometric_highpass_px", photo.highpass_radius_px, 1, 64);
  sc.pipeline.odometry.subpixel_target = r.get<bool>("registration.subpixel_target", sc.pipeline.odometry.subpixel_target);
  NormalOptions& normals = sc.pipeline.normals;
  normals.max_plane_residual_m =
      r.number("registration.max_plane_residual_mm", normals.max_plane_residual_m * 1e3, 0.05, 50.0) * 1e-3;
  normals.plane_points = r.get<bool>("registration.plane_points", normals.plane_points);
  normals.undistorted_grid = r.get<bool>("registration.undistorted_grid", normals.undistorted_grid);
  sc.pipeline.use_imu = r.get<bool>("registration.use_imu", sc.pipeline.use_imu);
  sc.pipeline.imu_bias_gain = r.number("registration.imu_bias_gain", sc.pipeline.imu_bias_gain, 0.0, 1.0);
  sc.inspection_method = r.choice("inspection.method", "thesis", {"thesis", "ours"});
  PipelineOptions& p = sc.pipeline;
  p.change_method = sc.inspection_method;
  p.lod.registration_sigma_m =
      r.number("inspection.registration_sigma_mm", p.lod.registration_sigma_m * 1e3, 0.0, 50.0) * 1e-3;
  p.lod.min_change_m = r.number("inspection.min_lod_mm", p.lod.min_change_m * 1e3, 0.0, 100.0) * 1e-3;
  p.lod.min_frames = std::uint32_t(r.integer("inspection.min_frames", int(p.lod.min_frames), 1, 1000));
  p.lod.min_backed_fraction = r.number("inspection.min_backed_fraction", p.lod.min_backed_fraction, 0.0, 1.0);
  p.lod.min_missing_views = r.number("inspection.min_missing_views", p.lod.min_missing_views, 0.0, 1000.0);
  p.lod.max_tail_fraction = r.number("inspection.max_tail_fraction", p.lod.max_tail_fraction, 0.0, 1.0);
  p.lod.min_missing_frames =
      std::uint32_t(r.integer("inspection.min_missing_frames", int(p.lod.min_missing_frames), 0, 1000));
  p.map_voxel_m = r.number("mapping.voxel_mm", 5.0, 1.0, 50.0) * 1e-3;
  p.normals.edge_radius_px = r.integer("mapping.edge_normal_radius_px", p.normals.edge_radius_px, 0,
                                       p.normals.window_radius_px - 1);
  p.change.octree_resolution_m = r.number("inspection.octree_resolution_mm", 10.0, 2.0, 100.0) * 1e-3;
  p.change.min_distance_m = r.number("inspection.min_change_mm", 6.0, 1.0, 100.0) * 1e-3;
  p.change.min_cluster_points = r.integer("inspection.min_cluster_points", 8, 1, 100000);
  p.change.min_observation_fraction =
      r.number("inspection.min_observation_fraction", p.change.min_observation_fraction, 0.0, 1.0);
  p.change.min_observations = static_cast<std::uint32_t>(
      r.integer("inspection.min_observations", static_cast<int>(p.change.min_observations), 1, 100000));
  sc.match_tolerance_m = r.number("scoring.match_tolerance_m", 0.05, 0.001, 1.0);
  RoadProfileOptions& rp = sc.road_profile;
  rp.sample_m = r.number("roughness.sample_mm", rp.sample_m * 1e3, 1.0, 100.0) * 1e-3;
  rp.band_half_width_m = r.number("roughness.band_half_width_mm", rp.band_half_width_m * 1e3, 1.0, 200.0) * 1e-3;
  rp.min_points = r.integer("roughness.min_points", rp.min_points, 1, 10000);
  rp.segment_m = r.number("roughness.segment_m", rp.segment_m, 1.0, 1000.0);
  rp.keep_m = r.number("roughness.keep_mm", rp.keep_m * 1e3, 10.0, 2000.0) * 1e-3;
  if (!(rp.keep_m > rp.band_half_width_m)) r.fail("roughness.keep_mm", "must exceed roughness.band_half_width_mm");

  if (sc.world_type == "road" && !sc.simulation.camera_fps.empty())
    r.fail("cameras.fps", "one rate for both cameras on a road: the wheel-path profiles take the two cameras together");
  // The registrations' bias measured on reference runs (experiment graph-oracle's
  // registration_bias.json), taken off the pose graph's edges: last, as the files are checked
  // against every registration option above.
  std::vector<std::string> bias_files = r.strings("mapping.registration_bias");
  std::vector<std::string> bias_axes = r.strings("mapping.registration_bias_axes");
  for (const std::string& a : bias_axes)
    if (std::find(kRegistrationBiasAxes.begin(), kRegistrationBiasAxes.end(), a) == kRegistrationBiasAxes.end())
      r.fail("mapping.registration_bias_axes", "'" + a + "' is not one of: roll, pitch, yaw, x, y, z");
  if (!bias_axes.empty() && bias_files.empty())
    r.fail("mapping.registration_bias_axes", "with mapping.registration_bias only");
  if (!bias_files.empty()) {
    if (!sc.pipeline.pose_graph) r.fail("mapping.registration_bias", "for the pose graph (mapping.global: posegraph)");
    // Relative paths from the scenario's folder.
    const std::filesystem::path folder = std::filesystem::path(path).parent_path();
    for (std::string& f : bias_files)
      if (std::filesystem::path(f).is_relative()) f = (folder / f).lexically_normal().string();
    try {
      readRegistrationBias(bias_files, bias_axes.empty() ? kRegistrationBiasAxes : bias_axes, sc.pipeline);
    } catch (const InputError& e) {
      r.fail("mapping.registration_bias", e.what());
    }
    sc.registration_bias = bias_files;
  }
  r.rejectUnknown();
  // What the keys allow one by one must also hold together (timing of a frame's captures).
  if (std::string e; !sc.simulation.IsValid(&e)) r.fail("cameras.fps", e);
  return sc;
}

}  // namespace scanbench
