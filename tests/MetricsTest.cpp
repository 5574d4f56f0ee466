// Trajectory metrics and defect matching against closed-form cases.
#include <gtest/gtest.h>

#include <random>

#include "core/Metrics.hpp"

namespace scanbench {
namespace {

Trajectory wavyTrajectory(int n) {
  Trajectory t;
  for (int i = 0; i < n; ++i) {
    TimedPose p;
    p.t = 0.5 * i;
    p.T.translation() = Eigen::Vector3d(0.05 * i, 0.01 * std::sin(0.3 * i), 0.002 * std::cos(0.2 * i));
    p.T.rotate(Eigen::AngleAxisd(0.01 * std::sin(0.1 * i), Eigen::Vector3d::UnitZ()));
    t.push_back(p);
  }
  return t;
}

TEST(Metrics, IdenticalTrajectoriesHaveZeroError) {
  const Trajectory t = wavyTrajectory(50);
  const TrajectoryMetrics m = evaluateTrajectory(t, t);
  EXPECT_EQ(m.poses, 50);
  EXPECT_NEAR(m.ate_rmse_m, 0.0, 1e-12);
  EXPECT_NEAR(m.rpe_trans_rmse_m, 0.0, 1e-12);
  EXPECT_NEAR(m.drift_percent, 0.0, 1e-9);
}

TEST(Metrics, RigidlyMovedCopyHasZeroErrorAndTheAlignmentIsRecovered) {
  const Trajectory truth = wavyTrajectory(50);
  Eigen::Isometry3d G = Eigen::Isometry3d::Identity();
  G.translate(Eigen::Vector3d(3.0, -2.0, 0.5));
  G.rotate(Eigen::AngleAxisd(0.7, Eigen::Vector3d(0.2, 0.3, 1.0).normalized()));
  Trajectory moved = truth;
  for (auto& p : moved) p.T = G * p.T;
  const TrajectoryMetrics m = evaluateTrajectory(moved, truth);
  EXPECT_NEAR(m.ate_rmse_m, 0.0, 1e-9);
  EXPECT_NEAR(m.rpe_trans_rmse_m, 0.0, 1e-9);
  EXPECT_NEAR(m.drift_percent, 0.0, 1e-7);
  EXPECT_TRUE(m.T_truth_estimate_full.isApprox(G.inverse(), 1e-9));
}

TEST(Metrics, FullAlignmentIsDeterminedOnAStraightLine) {
  // Positions on a line leave the rotation about it free; orientations fix it.
  Trajectory truth;
  for (int i = 0; i < 20; ++i) {
    TimedPose p;
    p.t = i;
    p.T.translation() = Eigen::Vector3d(0.1 * i, 0, 0);
    truth.push_back(p);
  }
  Eigen::Isometry3d G = Eigen::Isometry3d::Identity();
  G.rotate(Eigen::AngleAxisd(0.3, Eigen::Vector3d::UnitX()));
  Trajectory moved = truth;
  for (auto& p : moved) p.T = G * p.T;
  const TrajectoryMetrics m = evaluateTrajectory(moved, truth);
  const Eigen::Vector3d off_line(0.5, 1.0, 0.2);
  EXPECT_LT((m.T_truth_estimate_full * (G * off_line) - off_line).norm(), 1e-9);
}

TEST(Metrics, KnownOffsetGivesKnownAte) {
  const Trajectory truth = wavyTrajectory(40);
  Trajectory noisy = truth;
  // Alternating +-1 mm across the track: the best alignment cannot remove it.
  for (std::size_t i = 0; i < noisy.size(); ++i) noisy[i].T.translation().y() += (i % 2 ? 1e-3 : -1e-3);
  EXPECT_NEAR(evaluateTrajectory(noisy, truth).ate_rmse_m, 1e-3, 1e-5);
}

TEST(Metrics, ErrorSplitsAlongAndAcrossTheTrack) {
  // A cart turned 30 deg in the world moving along its own x: the estimate overstates every
  // step by 1 % along the motion and adds 0.1 mm sideways, alternating.
  Trajectory truth, estimate;
  const Eigen::Vector3d dir(std::cos(M_PI / 6), std::sin(M_PI / 6), 0.0);
  const Eigen::Vector3d side(-dir.y(), dir.x(), 0.0);
  for (int i = 0; i < 60; ++i) {
    TimedPose t, e;
    t.t = e.t = 0.5 * i;
    t.T.linear() = e.T.linear() = Eigen::AngleAxisd(M_PI / 6, Eigen::Vector3d::UnitZ()).toRotationMatrix();
    t.T.translation() = 0.05 * i * dir;
    e.T.translation() = 0.0505 * i * dir + (i % 2 ? 1e-4 : 0.0) * side;
    truth.push_back(t);
    estimate.push_back(e);
  }
  const TrajectoryMetrics m = evaluateTrajectory(estimate, truth);
  EXPECT_NEAR(m.along_track_drift_percent, 1.0, 1e-6);
  EXPECT_NEAR(m.along_track_mean_m, 0.5e-3, 1e-9);
  EXPECT_NEAR(m.along_track_rmse_m, 0.5e-3, 1e-9);
  EXPECT_NEAR(m.cross_track_rmse_m, 1e-4, 1e-9);
  // Over 1 m (20 steps): 10 mm too far.
  EXPECT_NEAR(m.rpe_1m_trans_rmse_m, 0.01, 2e-4);
  EXPECT_NEAR(m.rpe_1m_rot_rmse_rad, 0.0, 1e-9);
}

TEST(Metrics, MatchDefectsOneToOneWithinTolerance) {
  const std::vector<DefectPoint> truth = {{"raised_spike", {0, 0, 0}}, {"raised_spike", {1, 0, 0}}};
  const std::vector<DefectPoint> detected = {
      {"raised_spike", {0.01, 0, 0}}, {"raised_spike", {0.02, 0, 0}}, {"raised_spike", {3, 0, 0}}};
  const DefectMatch m = matchDefects(detected, truth, 0.05);
  EXPECT_EQ(m.true_positives, 1);
  EXPECT_EQ(m.false_positives, 2);
  EXPECT_EQ(m.false_negatives, 1);
  EXPECT_DOUBLE_EQ(m.precision, 1.0 / 3.0);
  EXPECT_DOUBLE_EQ(m.recall, 0.5);
  EXPECT_EQ(m.detection_to_truth[0], 0);  // the closer one wins
  EXPECT_EQ(m.detection_to_truth[1], -1);
}

TEST(Metrics, ExtendedDefectsMatchOverTheirFootprintAndScoreByType) {
  // A 2 m crack (footprint radius 1 m), a pothole 0.4 m across, a spike.
  std::vector<DefectPoint> truth = {{"crack", {10, 0, 0}, 1.0, -20}, {"pothole", {20, 1, 0}, 0.2, -50},
                                    {"raised_spike", {30, 0, 0}, 0.0, 15}};
  const std::vector<DefectPoint> detected = {
      {"crack", {9.4, 0.02, 0}, 0.0, -12},     // a piece of the crack, 0.6 m from its middle
      {"crack", {10.7, 0.0, 0}, 0.0, -18},     // another: a fragment, neither true nor false
      {"crack", {20.1, 1.0, 0}, 0.0, -44},     // the pothole, mistyped
      {"raised_spike", {30.2, 0, 0}, 0.0, 14}, // 0.2 m off a point defect: false
  };
  const DefectMatch m = matchDefects(detected, truth, 0.05);
  EXPECT_EQ(m.true_positives, 2);
  EXPECT_EQ(m.fragments, 1);
  EXPECT_EQ(m.false_positives, 1);
  EXPECT_EQ(m.false_negatives, 1);
  EXPECT_EQ(m.detection_to_truth[0], 0);  // the nearer piece is the match ...
  EXPECT_EQ(m.fragment_of[1], 0);         // ... the other a fragment of it
  EXPECT_EQ(m.detection_to_truth[2], 1);
  EXPECT_EQ(m.detection_to_truth[3], -1);
  EXPECT_DOUBLE_EQ(m.precision, 2.0 / 3.0);
  const std::vector<TypeScore> scores = scoreDefectTypes(detected, truth, m);
  ASSERT_EQ(scores.size(), 3u);
  EXPECT_EQ(scores[0].type, "crack");
  EXPECT_EQ(scores[0].detected, 2);  // the fragment not counted
  EXPECT_EQ(scores[0].typed, 1);
  EXPECT_DOUBLE_EQ(scores[0].precision, 0.5);  // one of its two detections was the pothole
  EXPECT_DOUBLE_EQ(scores[0].recall, 1.0);
  EXPECT_NEAR(scores[0].height_error_mean_mm, 8.0, 1e-12);
  EXPECT_EQ(scores[1].type, "pothole");
  EXPECT_EQ(scores[1].found, 1);
  EXPECT_EQ(scores[1].typed, 0);
  EXPECT_DOUBLE_EQ(scores[1].found_recall, 1.0);
  EXPECT_DOUBLE_EQ(scores[1].recall, 0.0);
  EXPECT_EQ(scores[2].type, "raised_spike");
  EXPECT_DOUBLE_EQ(scores[2].recall, 0.0);
  EXPECT_DOUBLE_EQ(scores[2].precision, 0.0);
  EXPECT_TRUE(std::isnan(scores[2].position_error_mean_m));
}

}  // namespace
}  // namespace scanbench
