// Scenario parsing: defaults, --set overrides, and random defects resolved deterministically.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>

#include "TestWorlds.hpp"
#include "bench/RegistrationBias.hpp"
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
  // Ours' color term: on by default (used only where the geometry is ill-conditioned), off at 0.
  EXPECT_DOUBLE_EQ(sc.pipeline.odometry.photometric.weight_m, 0.5);
  EXPECT_DOUBLE_EQ(loadScenario(path, {"registration.photometric_weight_mm=0"}).pipeline.odometry.photometric.weight_m, 0.0);
  EXPECT_THROW(loadScenario(path, {"registration.photometric_weight_mm=-1"}), InputError);
  EXPECT_FALSE(sc.pipeline.odometry.subpixel_target);
  EXPECT_TRUE(loadScenario(path, {"registration.subpixel_target=true"}).pipeline.odometry.subpixel_target);
  EXPECT_DOUBLE_EQ(sc.pipeline.normals.max_plane_residual_m, 0.0025);
  EXPECT_DOUBLE_EQ(loadScenario(path, {"registration.max_plane_residual_mm=1.8"}).pipeline.normals.max_plane_residual_m,
                   0.0018);
  EXPECT_THROW(loadScenario(path, {"registration.max_plane_residual_mm=0"}), InputError);
  EXPECT_FALSE(sc.pipeline.normals.plane_points);
  EXPECT_TRUE(loadScenario(path, {"registration.plane_points=true"}).pipeline.normals.plane_points);
  EXPECT_THROW(loadScenario(path, {"registration.plane_points=3"}), InputError);
  EXPECT_FALSE(sc.pipeline.normals.undistorted_grid);
  EXPECT_TRUE(loadScenario(path, {"registration.undistorted_grid=true"}).pipeline.normals.undistorted_grid);
  // A rig measured by hand, and its extrinsics refined from the run.
  EXPECT_EQ(sc.simulation.extrinsic_error_deg, 0.0);
  EXPECT_FALSE(sc.pipeline.refine_extrinsics);
  const Scenario hand = loadScenario(path, {"cameras.extrinsic_error_deg=0.5", "cameras.extrinsic_error_mm=5",
                                            "mapping.refine_extrinsics=true", "mapping.extrinsic_prior_deg=1",
                                            "mapping.extrinsic_prior_mm=8", "mapping.extrinsic_gap=4"});
  EXPECT_DOUBLE_EQ(hand.simulation.extrinsic_error_deg, 0.5);
  EXPECT_DOUBLE_EQ(hand.simulation.extrinsic_error_mm, 5.0);
  EXPECT_EQ(hand.simulation.calibration_seed, hand.seed);
  EXPECT_TRUE(hand.pipeline.refine_extrinsics);
  EXPECT_DOUBLE_EQ(hand.pipeline.extrinsics.refine.prior_rotation_deg, 1.0);
  EXPECT_DOUBLE_EQ(hand.pipeline.extrinsics.refine.prior_translation_mm, 8.0);
  EXPECT_EQ(hand.pipeline.extrinsics.gap, 4);
  EXPECT_DOUBLE_EQ(hand.pipeline.extrinsics.refine.heading_vertical_sigma_mm_per_m, 1.0);
  EXPECT_DOUBLE_EQ(
      loadScenario(path, {"world.type=road"}).pipeline.extrinsics.refine.heading_vertical_sigma_mm_per_m, 8.0);
  EXPECT_DOUBLE_EQ(loadScenario(path, {"mapping.extrinsic_heading_vertical_sigma_mm_per_m=3"})
                       .pipeline.extrinsics.refine.heading_vertical_sigma_mm_per_m,
                   3.0);
  EXPECT_THROW(loadScenario(path, {"cameras.extrinsic_error_deg=11"}), InputError);
  EXPECT_THROW(loadScenario(path, {"mapping.extrinsic_prior_deg=0"}), InputError);
  EXPECT_THROW(loadScenario(path, {"cameras"}), InputError);            // no '='
  EXPECT_THROW(loadScenario(path, {"world.length_m=[1, 2"}), InputError);  // bad YAML value
}

TEST(Scenario, RegistrationBiasFilesAreReadFromTheScenariosFolder) {
  // A bias file as experiment graph-oracle writes it, for the scenario's own registration
  // settings, beside the scenario: named relative to it, its bias reaches the pipeline.
  const std::string path = scenarioFile("bias", "mapping: {global: posegraph, posegraph_span: 2}\n");
  const std::string folder = std::filesystem::path(path).parent_path().string();
  const Scenario plain = loadScenario(path, {});
  EXPECT_TRUE(plain.pipeline.registration_bias.empty());
  EXPECT_TRUE(plain.registration_bias.empty());
  nlohmann::json gaps = nlohmann::json::array();
  for (int g = 1; g <= 2; ++g)
    gaps.push_back({{"gap", g}, {"edges", 10 * g}, {"baseline_m", 0.05 * g},
                    {"rotation_rad", {1e-6 * g, -2e-6, 3e-6}}, {"translation_m", {-1e-5 * g, 2e-6, 0.0}}});
  std::ofstream(folder + "/bias.json") << nlohmann::json{{"registration", registrationBiasConditions(plain.pipeline)},
                                                         {"gaps", gaps}}.dump();
  const Scenario sc = loadScenario(path, {"mapping.registration_bias=bias.json"});
  ASSERT_EQ(sc.pipeline.registration_bias.size(), 2u);
  EXPECT_DOUBLE_EQ(sc.pipeline.registration_bias.at(2)[0], 2e-6);
  EXPECT_DOUBLE_EQ(sc.pipeline.registration_bias.at(2)[3], -2e-5);
  EXPECT_EQ(sc.registration_bias, std::vector<std::string>{folder + "/bias.json"});
  // Only the axes asked for; a list of files is pooled (the same file twice is the file).
  const Scenario x = loadScenario(path, {"mapping.registration_bias=[bias.json, " + folder + "/bias.json]",
                                         "mapping.registration_bias_axes=[x]"});
  ASSERT_EQ(x.pipeline.registration_bias.size(), 2u);
  EXPECT_EQ(x.pipeline.registration_bias.at(1)[0], 0.0);
  EXPECT_EQ(x.pipeline.registration_bias.at(1)[4], 0.0);
  EXPECT_DOUBLE_EQ(x.pipeline.registration_bias.at(1)[3], -1e-5);
  // Bad input names the key and what is wrong.
  const auto error = [&](const std::vector<std::string>& sets) {
    try {
      loadScenario(path, sets);
    } catch (const InputError& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  const std::string key = "mapping.registration_bias";
  for (const auto& [sets, words] : std::vector<std::pair<std::vector<std::string>, std::vector<std::string>>>{
           {{key + "_axes=[x]"}, {key + "_axes", "with mapping.registration_bias only"}},
           {{key + "=bias.json", key + "_axes=[heave]"}, {key + "_axes", "heave"}},
           {{key + "=bias.json", "mapping.global=chain"}, {key, "posegraph"}},
           {{key + "=bias.json", "registration.plane_points=true"}, {key, folder + "/bias.json", "plane_points"}},
           {{key + "=bias.json", "mapping.posegraph_span=3"}, {key, "gap 3"}},
           {{key + "=missing.json"}, {key, folder + "/missing.json", "not found"}},
           {{key + "={file: bias.json}"}, {key, "a string or a list of strings"}}}) {
    const std::string e = error(sets);
    for (const std::string& w : words) EXPECT_NE(e.find(w), std::string::npos) << sets.front() << ": " << e;
  }
}

TEST(Scenario, VehicleKeysReachBothVehicles) {
  const std::string path = scenarioFile("vehicle", "seed: 3\nworld: {type: road, length_m: 12}\n");
  const Scenario road = loadScenario(path, {"vehicle.speed_profile=[[0, 0], [2, 0.8], [9, 0]]", "cameras.mount_compliant=true",
                                            "cameras.mount_frequency_hz=40", "vehicle.spring_n_per_m=12000",
                                            "cameras.height_m=1.2", "world.joint_dip_mm=2"});
  const SimulationOptions& s = road.simulation;
  EXPECT_DOUBLE_EQ(s.trailer.speed_mps, 0.8);  // the profile's top speed
  ASSERT_EQ(s.trailer.speed_profile.size(), 3u);
  EXPECT_DOUBLE_EQ(s.trailer.speed_profile[2][0], 9.0);
  EXPECT_EQ(s.cart.speed_profile, s.trailer.speed_profile);
  EXPECT_TRUE(s.trailer.mount.compliant && s.cart.mount.compliant);
  EXPECT_DOUBLE_EQ(s.trailer.mount.frequency_hz, 40.0);
  EXPECT_DOUBLE_EQ(s.trailer.spring_n_per_m, 12000.0);
  EXPECT_DOUBLE_EQ(s.road_rig.height_m, 1.2);
  EXPECT_DOUBLE_EQ(s.road_rig.spacing_m, 1.8);  // over the wheel paths
  EXPECT_DOUBLE_EQ(s.trailer.wheel_radius_m, RoadTrailerOptions{}.wheel_radius_m);  // the road vehicle's defaults
  EXPECT_DOUBLE_EQ(road.world.joint_dip_m, 0.002);
  EXPECT_THROW(loadScenario(path, {"vehicle.speed_profile=[[0, 0], [2]]"}), InputError);
  EXPECT_THROW(loadScenario(path, {"vehicle.speed_profile=[[0, 0], [2, 9]]"}), InputError);  // over 5 m/s
  EXPECT_THROW(loadScenario(path, {"cameras.mount_frequency_hz=500"}), InputError);
  const Scenario rail = loadScenario(scenarioFile("vehicle_rail", "seed: 3\n"), {"vehicle.contact_timeconst_s=0.008"});
  EXPECT_DOUBLE_EQ(rail.simulation.cart.wheel_radius_m, RailCartOptions{}.wheel_radius_m);
  EXPECT_DOUBLE_EQ(rail.simulation.cart.contact_timeconst_s, 0.008);
  EXPECT_FALSE(rail.simulation.cart.mount.compliant);
}

TEST(Scenario, SensorLensColorAndEffectKeys) {
  const std::string path = scenarioFile("sensor", "seed: 3\n");
  const Scenario d = loadScenario(path);
  EXPECT_DOUBLE_EQ(d.simulation.sensor.intrinsics.k2, -0.26819);  // the factory lens by default
  EXPECT_EQ(d.simulation.sensor.color.intrinsics.width, 1920);
  const Scenario sc = loadScenario(path, {"sensor.color_scale=0.5", "sensor.k1=0", "sensor.k2=0", "sensor.k3=0",
                                          "sensor.multipath=true", "cameras.clock_jitter_ms=1", "output.exr=true"});
  EXPECT_EQ(sc.simulation.sensor.color.intrinsics.width, 960);
  EXPECT_EQ(sc.simulation.sensor.color.intrinsics.height, 540);
  EXPECT_DOUBLE_EQ(sc.simulation.sensor.color.intrinsics.cx, 479.5);
  EXPECT_FALSE(sc.simulation.sensor.intrinsics.hasDistortion());
  EXPECT_TRUE(sc.simulation.sensor.multipath);
  EXPECT_DOUBLE_EQ(sc.simulation.clock_jitter_s, 0.001);
  EXPECT_TRUE(sc.simulation.output.exr);
  try {
    loadScenario(path, {"sensor.k1=-1.5"});
    FAIL() << "a folding lens must be refused";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("sensor.k1"), std::string::npos) << e.what();
  }
  EXPECT_THROW(loadScenario(path, {"sensor.color_scale=2"}), InputError);
  EXPECT_THROW(loadScenario(path, {"output.color_format=bmp"}), InputError);
  EXPECT_THROW(loadScenario(path, {"sensor.multipath_samples=0"}), InputError);
  EXPECT_THROW(loadScenario(path, {"sensor.color_delay_ms=40"}), InputError);  // beyond color pairing
  // A frame's captures must end before the next begins: 30 FPS leaves 33 ms, and 15 ms
  // between the frequencies makes them span 30 ms, plus 10 ms between the cameras.
  EXPECT_EQ(loadScenario(path, {}).simulation.sensor.depth_stamp, "first_capture");
  EXPECT_EQ(loadScenario(path, {"sensor.depth_stamp=depth"}).simulation.sensor.depth_stamp, "depth");
  EXPECT_THROW(loadScenario(path, {"sensor.depth_stamp=middle"}), InputError);
  EXPECT_NO_THROW(loadScenario(path, {"cameras.fps=30", "sensor.subframe_interval_ms=15"}));
  try {
    loadScenario(path, {"cameras.fps=30", "sensor.subframe_interval_ms=15", "cameras.capture_offset_ms=10"});
    FAIL() << "overlapping frames must be refused";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("between frames"), std::string::npos) << e.what();
  }
}

TEST(Scenario, PerCameraFrameRatesImuAndSkipEdgeKeys) {
  const std::string path = scenarioFile("rates", "seed: 3\ncameras: {fps: 10}\n");
  const Scenario one = loadScenario(path);
  EXPECT_TRUE(one.simulation.camera_fps.empty());
  EXPECT_DOUBLE_EQ(one.simulation.rigFramesPerSecond(), 10.0);
  // One camera's rate: the list is made from the every-camera rate.
  const Scenario mixed = loadScenario(path, {"cameras[1].fps=2.5"});
  ASSERT_EQ(mixed.simulation.camera_fps.size(), 2u);
  EXPECT_DOUBLE_EQ(mixed.simulation.camera_fps[0], 10.0);
  EXPECT_DOUBLE_EQ(mixed.simulation.camera_fps[1], 2.5);
  EXPECT_DOUBLE_EQ(mixed.simulation.fps, 10.0);
  EXPECT_DOUBLE_EQ(mixed.simulation.rigFramesPerSecond(), 10.0);  // 2.5 FPS falls on every 4th
  EXPECT_DOUBLE_EQ(loadScenario(path, {"cameras.fps=[5, 2]"}).simulation.rigFramesPerSecond(), 6.0);
  EXPECT_DOUBLE_EQ(loadScenario(path, {"cameras.fps=[5, 2]"}).simulation.cameraFramesPerSecond(2), 7.0);
  EXPECT_TRUE(loadScenario(path, {"cameras.fps=[6, 6]"}).simulation.camera_fps.empty());  // one rate after all
  EXPECT_THROW(loadScenario(path, {"cameras.fps=[5, 4]"}), InputError);        // not both 30/n
  EXPECT_THROW(loadScenario(path, {"cameras.fps=[5, 2, 1]"}), InputError);     // three for two cameras
  EXPECT_THROW(loadScenario(path, {"cameras.fps=[5, 40]"}), InputError);
  EXPECT_THROW(loadScenario(path, {"cameras[0].angle_deg=10"}), InputError);   // only fps per camera
  EXPECT_THROW(loadScenario(path, {"cameras[2].fps=5"}), InputError);
  const Scenario keys = loadScenario(path, {"registration.use_imu=false", "registration.imu_bias_gain=0.3",
                                            "mapping.skip_edge_blur_exponent=1", "mapping.gravity=true",
                                            "mapping.gravity_sigma_floor_mps2=0.003", "mapping.gyro=true",
                                            "mapping.gyro_noise_density=2e-4", "mapping.gyro_bias_walk=1e-4"});
  EXPECT_TRUE(keys.pipeline.use_gyro);
  EXPECT_DOUBLE_EQ(keys.pipeline.gyro_noise_density, 2e-4);
  EXPECT_DOUBLE_EQ(keys.pipeline.graph.gyro_bias_walk, 1e-4);
  EXPECT_FALSE(loadScenario(path).pipeline.use_gyro);
  EXPECT_THROW(loadScenario(path, {"mapping.gyro_noise_density=0"}), InputError);
  EXPECT_THROW(loadScenario(path, {"mapping.gyro_bias_walk=-1"}), InputError);
  EXPECT_FALSE(keys.pipeline.use_imu);
  EXPECT_TRUE(keys.pipeline.use_gravity);
  EXPECT_DOUBLE_EQ(keys.pipeline.gravity_sigma_floor_mps2, 0.003);
  EXPECT_FALSE(loadScenario(path).pipeline.use_gravity);
  EXPECT_THROW(loadScenario(path, {"mapping.gravity_sigma_floor_mps2=0"}), InputError);
  EXPECT_DOUBLE_EQ(keys.pipeline.imu_bias_gain, 0.3);
  EXPECT_DOUBLE_EQ(keys.pipeline.skip_edge_blur_exponent, 1.0);
  EXPECT_THROW(loadScenario(path, {"registration.imu_bias_gain=2"}), InputError);
  const Scenario color = loadScenario(path, {"registration.photometric_always=true", "registration.lamp_shading_frames=300",
                                             "registration.photometric_highpass_px=5"});
  EXPECT_FALSE(color.pipeline.odometry.photometric.only_when_degenerate);
  EXPECT_EQ(color.pipeline.lamp_shading_frames, 300u);
  EXPECT_EQ(color.pipeline.odometry.photometric.highpass_radius_px, 5);
  EXPECT_EQ(loadScenario(path).pipeline.odometry.photometric.highpass_radius_px, 2);
  EXPECT_THROW(loadScenario(path, {"registration.photometric_highpass_px=0"}), InputError);
  EXPECT_THROW(loadScenario(path, {"registration.photometric_highpass_px=2.5"}), InputError);
  EXPECT_TRUE(loadScenario(path).pipeline.odometry.photometric.only_when_degenerate);
  EXPECT_EQ(loadScenario(path).pipeline.lamp_shading_frames, 0u);
  EXPECT_THROW(loadScenario(path, {"registration.lamp_shading_frames=-1"}), InputError);
  EXPECT_THROW(loadScenario(path, {"registration.photometric_always=maybe"}), InputError);
  EXPECT_THROW(loadScenario(path, {"cameras[1x].fps=5"}), InputError);
  // The cameras' offset must say clearly whether their frames make one rig frame when read
  // (within 20 ms) or two; frames of different instants must lie further apart than that.
  EXPECT_NO_THROW(loadScenario(path, {"cameras.capture_offset_ms=5"}));
  EXPECT_NO_THROW(loadScenario(path, {"cameras.capture_offset_ms=40"}));
  EXPECT_THROW(loadScenario(path, {"cameras.capture_offset_ms=19", "cameras.clock_jitter_ms=1"}), InputError);
  EXPECT_THROW(loadScenario(path, {"cameras.fps=[30, 15]", "cameras.capture_offset_ms=15"}), InputError);
  const std::string road = scenarioFile("rates_road", "seed: 3\nworld: {type: road, length_m: 10}\n");
  EXPECT_THROW(loadScenario(road, {"cameras[1].fps=1"}), InputError);  // the profiles take both cameras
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

TEST(Scenario, EveryRailDefectTypeCanBeRandom) {
  const std::string path = scenarioFile("random_all", R"(seed: 9
world: {length_m: 30, joint_bar_in: 36}
defects:
  random: {count: 14, types: [missing_bolt, gauge_widening, gauge_object, raised_spike, missing_spike, foreign_object, vegetation]}
)");
  const Scenario sc = loadScenario(path);
  EXPECT_EQ(sc.missing_bolts.size(), 2u);
  EXPECT_EQ(sc.gauge_widening.size(), 2u);
  EXPECT_EQ(sc.gauge_objects.size(), 2u);
  for (const auto& b : sc.missing_bolts) EXPECT_LT(b.bolt, 6);  // 36 in bars have 6
  const auto& w = sc.gauge_widening;
  EXPECT_FALSE(w[0].rail == w[1].rail && w[0].x_m < w[1].x_m + w[1].length_m && w[1].x_m < w[0].x_m + w[0].length_m);
  const World world = buildRailWorld(sc.inspectionWorld());
  std::map<std::string, int> types;
  for (const auto& d : world.defects) {
    ++types[d.type];
    if (d.type == "foreign_object" && d.kind == "gauge") {
      // Between the rails, on a tie or among the crib's stones.
      EXPECT_LT(std::abs(d.position.y()), world.rail.gauge_m / 2);
      EXPECT_GT(d.height_mm, 10.0);
    }
  }
  EXPECT_EQ(types["missing_bolt"], 2);
  EXPECT_EQ(types["gauge_widening"], 2);
  EXPECT_EQ(types["foreign_object"], 4);  // two on railheads, two in the gauge
  // Objects' sizes come from the size range.
  const Scenario big = loadScenario(path, {"defects.random.size_mm=[70, 90]"});
  for (const auto& g : big.gauge_objects) EXPECT_TRUE(g.size_mm >= 70 && g.size_mm <= 90) << g.size_mm;
  for (const auto& g : big.railhead_objects) EXPECT_TRUE(g.size_mm >= 70 && g.size_mm <= 90) << g.size_mm;
  EXPECT_THROW(loadScenario(path, {"defects.random.size_mm=[90, 70]"}), InputError);
  EXPECT_THROW(loadScenario(path, {"defects.random.size_mm=big"}), InputError);
  // A track without joints cannot lose a bolt.
  EXPECT_THROW(loadScenario(path, {"world.first_joint_x_m=100"}), InputError);
}

}  // namespace
}  // namespace scanbench
