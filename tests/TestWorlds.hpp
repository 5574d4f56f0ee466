#pragma once
// Small seeded worlds and rendered rig frames shared by the tests.
#include <gtest/gtest.h>

#include <filesystem>
#include <string>

#include "core/Pipeline.hpp"
#include "scenes/RailWorld.hpp"
#include "sim/KinectV2Model.hpp"
#include "sim/RailRig.hpp"

namespace scanbench::testing {

/// A short straight track with few stones (fast to build and cast).
inline RailWorldOptions tinyTrack(double length_m = 2.5, std::uint64_t seed = 11) {
  RailWorldOptions o;
  o.seed = seed;
  o.length_m = length_m;
  o.first_joint_x_m = 100.0;  // no joint
  o.ballast_stones_per_m2 = 200.0;
  return o;
}

/// Renders the rail rig at `T_world_cart` into a RigFrame.
inline RigFrame renderRig(const World& world, const RayCaster& caster, const KinectV2Model& sensor,
                          const RigCalibration& rig, const Eigen::Isometry3d& T_world_cart,
                          int index, std::uint64_t noise_seed = 5) {
  RigFrame f;
  f.index = index;
  for (std::size_t c = 0; c < rig.cameras.size(); ++c)
    f.frames.push_back(sensor.render(caster, world, T_world_cart * rig.cameras[c].T_cart_cam,
                                     index * 0.5, int(c), noise_seed, (std::uint64_t(index) << 8) | c));
  return f;
}

inline RigCalibration railRig(const World& world) {
  RigCalibration rig;
  rig.cameras = railRigCameras(world.rail, RailRigOptions{}, KinectV2Options{}.intrinsics);
  return rig;
}

/// Cart frame on the track at x (railhead-top height, centred).
inline Eigen::Isometry3d cartAt(const World& world, double x) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.translation() = Eigen::Vector3d(x, 0, world.rail.rail_top_z_m);
  return T;
}

/// A fresh empty directory under the system temp folder.
inline std::string tempDir(const std::string& name) {
  const auto p = std::filesystem::temp_directory_path() / ("scanbench_test_" + name);
  std::filesystem::remove_all(p);
  std::filesystem::create_directories(p);
  return p.string();
}

/// A test suite sharing one tiny track and its ray caster (built once per suite) and a
/// default Kinect v2 model.
class TinyTrackSuite : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    world_ = new World(buildRailWorld(tinyTrack()));
    caster_ = new RayCaster(world_->mesh);
  }
  static void TearDownTestSuite() {
    delete caster_;
    delete world_;
    caster_ = nullptr;
    world_ = nullptr;
  }
  static inline World* world_ = nullptr;
  static inline RayCaster* caster_ = nullptr;
  KinectV2Model sensor_{KinectV2Options{}};
};

}  // namespace scanbench::testing
