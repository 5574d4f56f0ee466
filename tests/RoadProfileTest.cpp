// Wheel-path profiles from a map: a synthetic road of known profile, tilted and turned in the
// map frame, measured back with its IRI.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "core/Error.hpp"
#include "core/RoadProfile.hpp"

namespace scanbench {
namespace {

/// The true elevation along the road (u: along, v: across, left positive).
double trueProfile(double u, double v) {
  const double wave = 0.004 * std::sin(2 * M_PI * u / 2.7) + 0.0015 * std::sin(2 * M_PI * u / 0.9 + v);
  return v > 0 ? wave : 0.7 * wave + 0.002 * std::cos(2 * M_PI * u / 5.0);
}

struct SyntheticRoad {
  std::vector<MapPoint> map;
  std::vector<Trajectory> cameras;
};

/// A 14 m road seen from two cameras 1.8 m apart: map points every 5 mm with 0.5 mm of noise,
/// the road's frame turned by `yaw` and tilted by a 2 % grade and a 1 % cross slope.
SyntheticRoad makeRoad(double yaw) {
  SyntheticRoad r;
  std::mt19937 rng(3);
  std::normal_distribution<double> noise(0.0, 5e-4);
  const Eigen::Rotation2Dd R(yaw);
  for (double u = -0.4; u <= 14.4; u += 0.005)
    for (double v = -1.3; v <= 1.3; v += 0.005) {
      const Eigen::Vector2d xy = R * Eigen::Vector2d(u, v);
      MapPoint p;
      p.position = Eigen::Vector3d(xy.x(), xy.y(), 0.02 * u + 0.01 * v + trueProfile(u, v) + noise(rng)).cast<float>();
      p.normal = Eigen::Vector3f::UnitZ();
      p.observations = 4;
      r.map.push_back(p);
    }
  r.cameras.resize(2);
  for (double u = 0.0; u <= 14.0 + 1e-9; u += 0.08)
    for (int c = 0; c < 2; ++c) {
      TimedPose pose;
      pose.t = u / 0.4;
      const Eigen::Vector2d xy = R * Eigen::Vector2d(u, c == 0 ? 0.9 : -0.9);
      pose.T.translation() = Eigen::Vector3d(xy.x(), xy.y(), 0.02 * u + 0.75);
      r.cameras[c].push_back(pose);
    }
  return r;
}

class RoadProfileTest : public ::testing::TestWithParam<double> {};

TEST_P(RoadProfileTest, RecoversTheWheelPathProfilesAndTheirIri) {
  const SyntheticRoad road = makeRoad(GetParam());
  const RoadProfileOptions options;
  const RoadProfiles rp = measureRoadProfiles(road.map, road.cameras, {"cam0", "cam1"}, options);
  ASSERT_EQ(rp.paths.size(), 2u);
  EXPECT_EQ(rp.paths[0].camera, "cam0");  // left first
  EXPECT_NEAR(rp.paths[0].lateral_m, 0.9, 1e-3);
  EXPECT_NEAR(rp.paths[1].lateral_m, -0.9, 1e-3);
  // The map covers 0.4 m before the first frame and after the last.
  EXPECT_NEAR(rp.station0_m, -0.4, 0.02);
  EXPECT_NEAR(rp.station0_m + (rp.centre_map.size() - 1) * rp.sample_m, 14.4, 0.02);
  for (int w = 0; w < 2; ++w) {
    const WheelPathProfile& p = rp.paths[w];
    EXPECT_DOUBLE_EQ(p.coverage, 1.0);
    std::vector<double> truth(p.z_m.size());
    double sq = 0, mean = 0;
    for (std::size_t i = 0; i < truth.size(); ++i) {
      const double u = rp.station0_m + i * rp.sample_m;
      truth[i] = trueProfile(u, w == 0 ? 0.9 : -0.9);
      mean += p.z_m[i] - truth[i];
    }
    mean /= truth.size();
    for (std::size_t i = 0; i < truth.size(); ++i) sq += std::pow(p.z_m[i] - truth[i] - mean, 2);
    // The plane takes out the grade and the cross slope; what is left is the profile and the
    // median of a few noisy points.
    EXPECT_LT(std::sqrt(sq / truth.size()), 3e-4) << "wheel path " << w;
    const double iri_truth = internationalRoughnessIndex(truth, rp.sample_m);
    EXPECT_NEAR(p.iri_m_per_km, iri_truth, 0.03 * iri_truth) << "wheel path " << w;
    ASSERT_EQ(p.segment_iri_m_per_km.size(), 1u);  // 14.8 m: one full 10 m segment
  }
  EXPECT_NEAR(rp.plane(1), 0.02 * std::cos(GetParam()) - 0.01 * std::sin(GetParam()), 2e-4);
}

INSTANTIATE_TEST_SUITE_P(Headings, RoadProfileTest, ::testing::Values(0.0, 0.6));

// Built as the map comes a metre at a time (the cameras ahead of it), keeping only the points
// along the cameras' tracks: the profiles the whole map gives, from a fifth of its points; a
// camera straying from its wheel path farther than the points were kept along is an error.
TEST(RoadProfile, BuiltAsTheMapComesIsTheWholeMapsProfile) {
  const SyntheticRoad road = makeRoad(0.6);
  const RoadProfiles whole = measureRoadProfiles(road.map, road.cameras, {"cam0", "cam1"}, {});
  std::size_t kept = 0;
  auto build = [&](const std::vector<Trajectory>& cameras) {
    RoadProfileBuilder builder(RoadProfileOptions{});
    std::size_t next_pose = 0;
    std::vector<MapPoint> part;
    const Eigen::Rotation2Dd R(0.6);
    auto along = [&](const Eigen::Vector3f& p) { return (R.inverse() * p.head<2>().cast<double>()).x(); };
    for (double u = -0.4; u < 14.5; u += 1.0) {
      for (; next_pose < cameras[0].size() && along(cameras[0][next_pose].T.translation().cast<float>()) <= u + 2.2;
           ++next_pose)
        for (std::size_t c = 0; c < cameras.size(); ++c) builder.addCameraPosition(c, cameras[c][next_pose].T.translation());
      part.clear();
      for (const MapPoint& p : road.map) {
        const double a = along(p.position);
        if ((a >= u || u < 0) && (a < u + 1.0 || u + 1.0 >= 14.5)) part.push_back(p);
      }
      builder.add(part);
    }
    EXPECT_EQ(builder.points(), road.map.size());
    kept = builder.keptPoints();
    return builder.finish(cameras, {"cam0", "cam1"});
  };
  const RoadProfiles built = build(road.cameras);
  EXPECT_LT(kept, road.map.size() / 5);
  EXPECT_NEAR(built.plane(1), whole.plane(1), 1e-9);
  EXPECT_EQ(built.station0_m, whole.station0_m);
  ASSERT_EQ(built.paths.size(), 2u);
  for (int w = 0; w < 2; ++w) {
    ASSERT_EQ(built.paths[w].z_m.size(), whole.paths[w].z_m.size());
    for (std::size_t i = 0; i < whole.paths[w].z_m.size(); ++i)
      ASSERT_NEAR(built.paths[w].z_m[i], whole.paths[w].z_m[i], 1e-7) << w << " " << i;
    EXPECT_NEAR(built.paths[w].iri_m_per_km, whole.paths[w].iri_m_per_km, 1e-6);
  }
  // cam0 weaves 15 cm either side of its line: its points were not kept far enough out.
  std::vector<Trajectory> weaving = road.cameras;
  for (std::size_t k = 0; k < weaving[0].size(); ++k)
    weaving[0][k].T.translation() += (Eigen::Rotation2Dd(0.6) * Eigen::Vector2d(0.0, k % 2 ? 0.15 : -0.15)).homogeneous().cwiseProduct(Eigen::Vector3d(1, 1, 0));
  EXPECT_THROW(build(weaving), InputError);
}

TEST(RoadProfile, TooLittleInputIsAnInputError) {
  SyntheticRoad road = makeRoad(0.0);
  EXPECT_THROW(measureRoadProfiles({}, road.cameras, {"cam0", "cam1"}, {}), InputError);
  // A rig standing still has no path to take a profile along.
  std::vector<Trajectory> still = road.cameras;
  for (auto& t : still) t.assign(20, t.front());
  EXPECT_THROW(measureRoadProfiles(road.map, still, {"cam0", "cam1"}, {}), InputError);
  // Cameras whose paths see no map point.
  std::vector<Trajectory> elsewhere = road.cameras;
  for (auto& t : elsewhere)
    for (auto& p : t) p.T.translation().y() += 50.0;
  EXPECT_THROW(measureRoadProfiles(road.map, elsewhere, {"cam0", "cam1"}, {}), InputError);
  RoadProfileOptions bad;
  bad.band_half_width_m = 0;
  std::string error;
  EXPECT_FALSE(bad.IsValid(&error));
  EXPECT_THROW(measureRoadProfiles(road.map, road.cameras, {"cam0", "cam1"}, bad), std::invalid_argument);
}

}  // namespace
}  // namespace scanbench
