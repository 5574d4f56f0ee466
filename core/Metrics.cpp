#include "core/Metrics.hpp"

#include <Eigen/SVD>
#include <algorithm>
#include <cmath>
#include <tuple>

#include "core/Error.hpp"

namespace scanbench {

Eigen::Isometry3d alignRigid(const std::vector<Eigen::Vector3d>& source,
                             const std::vector<Eigen::Vector3d>& target) {
  const std::size_t n = source.size();
  Eigen::Vector3d mu_s = Eigen::Vector3d::Zero(), mu_t = Eigen::Vector3d::Zero();
  for (std::size_t i = 0; i < n; ++i) {
    mu_s += source[i];
    mu_t += target[i];
  }
  mu_s /= double(n);
  mu_t /= double(n);
  Eigen::Matrix3d sigma = Eigen::Matrix3d::Zero();
  for (std::size_t i = 0; i < n; ++i) sigma += (target[i] - mu_t) * (source[i] - mu_s).transpose();
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(sigma, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d S = Eigen::Matrix3d::Identity();
  if (svd.matrixU().determinant() * svd.matrixV().determinant() < 0) S(2, 2) = -1;  // Umeyama eq. 43
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = svd.matrixU() * S * svd.matrixV().transpose();
  T.translation() = mu_t - T.linear() * mu_s;
  return T;
}

TrajectoryMetrics evaluateTrajectory(const Trajectory& estimate, const Trajectory& truth,
                                     double max_dt_s) {
  std::vector<std::pair<const TimedPose*, const TimedPose*>> pairs;
  for (const auto& e : estimate)
    if (const TimedPose* best = nearestPose(truth, e.t, max_dt_s)) pairs.emplace_back(&e, best);
  if (pairs.size() < 3)
    throw InputError("trajectory evaluation: only " + std::to_string(pairs.size()) +
                     " estimated poses have a ground-truth pose within " +
                     std::to_string(max_dt_s) + " s");
  TrajectoryMetrics m;
  m.poses = static_cast<int>(pairs.size());
  std::vector<Eigen::Vector3d> src, dst;
  for (const auto& [e, t] : pairs) {
    src.push_back(e->T.translation());
    dst.push_back(t->T.translation());
  }
  m.T_truth_estimate = alignRigid(src, dst);
  {
    // Each pose also contributes the tips of its axes at 1 m, which fixes the rotation.
    std::vector<Eigen::Vector3d> s_full = src, d_full = dst;
    for (const auto& [e, t] : pairs)
      for (int k = 0; k < 3; ++k) {
        s_full.push_back(e->T * Eigen::Vector3d::Unit(k));
        d_full.push_back(t->T * Eigen::Vector3d::Unit(k));
      }
    m.T_truth_estimate_full = alignRigid(s_full, d_full);
  }
  double sq = 0;
  for (std::size_t i = 0; i < src.size(); ++i) {
    const double e = (m.T_truth_estimate * src[i] - dst[i]).norm();
    sq += e * e;
    m.ate_max_m = std::max(m.ate_max_m, e);
  }
  m.ate_rmse_m = std::sqrt(sq / src.size());
  double sq_t = 0, sq_r = 0, sq_along = 0, sum_along = 0, sq_cross = 0;
  std::vector<double> path(pairs.size(), 0.0);  // true path length up to each pose
  for (std::size_t i = 1; i < pairs.size(); ++i) {
    const Eigen::Isometry3d dP = pairs[i - 1].first->T.inverse() * pairs[i].first->T;
    const Eigen::Isometry3d dQ = pairs[i - 1].second->T.inverse() * pairs[i].second->T;
    const Eigen::Isometry3d E = dQ.inverse() * dP;
    sq_t += E.translation().squaredNorm();
    sq_r += std::pow(Eigen::AngleAxisd(E.rotation()).angle(), 2);
    const double step = dQ.translation().norm();
    m.path_length_m += step;
    path[i] = m.path_length_m;
    if (step > 1e-9) {
      // E's translation is in the true frame i-1, as is the true motion dQ.
      const Eigen::Vector3d a = dQ.translation() / step;
      const double along = E.translation().dot(a);
      sq_along += along * along;
      sum_along += along;
      sq_cross += (E.translation() - along * a).squaredNorm();
    }
  }
  const double n_rel = double(pairs.size() - 1);
  m.rpe_trans_rmse_m = std::sqrt(sq_t / n_rel);
  m.rpe_rot_rmse_rad = std::sqrt(sq_r / n_rel);
  m.along_track_rmse_m = std::sqrt(sq_along / n_rel);
  m.along_track_mean_m = sum_along / n_rel;
  m.cross_track_rmse_m = std::sqrt(sq_cross / n_rel);
  m.along_track_drift_percent = m.path_length_m > 0 ? 100.0 * sum_along / m.path_length_m : 0;
  {
    double sq_t1 = 0, sq_r1 = 0;
    int n1 = 0;
    std::size_t j = 0;
    for (std::size_t i = 0; i < pairs.size(); ++i) {
      j = std::max(j, i);
      while (j < pairs.size() && path[j] - path[i] < 1.0) ++j;
      if (j == pairs.size()) break;
      const Eigen::Isometry3d dP = pairs[i].first->T.inverse() * pairs[j].first->T;
      const Eigen::Isometry3d dQ = pairs[i].second->T.inverse() * pairs[j].second->T;
      const Eigen::Isometry3d E = dQ.inverse() * dP;
      sq_t1 += E.translation().squaredNorm();
      sq_r1 += std::pow(Eigen::AngleAxisd(E.rotation()).angle(), 2);
      ++n1;
    }
    if (n1 > 0) {
      m.rpe_1m_trans_rmse_m = std::sqrt(sq_t1 / n1);
      m.rpe_1m_rot_rmse_rad = std::sqrt(sq_r1 / n1);
    }
  }
  const Eigen::Isometry3d dP = pairs.front().first->T.inverse() * pairs.back().first->T;
  const Eigen::Isometry3d dQ = pairs.front().second->T.inverse() * pairs.back().second->T;
  m.drift_percent =
      m.path_length_m > 0 ? 100.0 * (dQ.inverse() * dP).translation().norm() / m.path_length_m : 0;
  return m;
}

DefectMatch matchDefects(const std::vector<DefectPoint>& detected,
                         const std::vector<DefectPoint>& truth, double tolerance_m) {
  // Distance to a footprint: to its disc, horizontally, and in height.
  auto outside = [](const DefectPoint& d, const DefectPoint& t) {
    const Eigen::Vector3d e = d.position - t.position;
    const double horizontal = std::max(0.0, e.head<2>().norm() - t.radius_m);
    return std::hypot(horizontal, e.z());
  };
  std::vector<std::tuple<double, double, int, int>> candidates;
  for (int d = 0; d < int(detected.size()); ++d)
    for (int t = 0; t < int(truth.size()); ++t)
      if (const double out = outside(detected[d], truth[t]); out <= tolerance_m)
        candidates.emplace_back(out, (detected[d].position - truth[t].position).norm(), d, t);
  std::sort(candidates.begin(), candidates.end());
  DefectMatch m;
  m.detection_to_truth.assign(detected.size(), -1);
  m.fragment_of.assign(detected.size(), -1);
  std::vector<char> truth_used(truth.size(), 0);
  for (const auto& [out, dist, d, t] : candidates) {
    if (m.detection_to_truth[d] >= 0 || truth_used[t]) continue;
    m.detection_to_truth[d] = t;
    truth_used[t] = 1;
    ++m.true_positives;
  }
  for (const auto& [out, dist, d, t] : candidates)
    if (m.detection_to_truth[d] < 0 && m.fragment_of[d] < 0 && truth_used[t] && truth[t].radius_m > 0) {
      m.fragment_of[d] = t;
      ++m.fragments;
    }
  const int counted = int(detected.size()) - m.fragments;
  m.false_positives = counted - m.true_positives;
  m.false_negatives = int(truth.size()) - m.true_positives;
  m.precision = counted == 0 ? (truth.empty() ? 1.0 : 0.0) : double(m.true_positives) / counted;
  m.recall = truth.empty() ? 1.0 : double(m.true_positives) / truth.size();
  m.f1 = m.precision + m.recall > 0 ? 2 * m.precision * m.recall / (m.precision + m.recall) : 0;
  return m;
}

std::vector<TypeScore> scoreDefectTypes(const std::vector<DefectPoint>& detected,
                                        const std::vector<DefectPoint>& truth, const DefectMatch& match) {
  std::vector<TypeScore> scores;
  auto of = [&](const std::string& type) -> TypeScore& {
    for (auto& s : scores)
      if (s.type == type) return s;
    scores.push_back({});
    scores.back().type = type;
    return scores.back();
  };
  for (const auto& t : truth) ++of(t.type).truth;
  for (std::size_t d = 0; d < detected.size(); ++d)
    if (match.fragment_of.empty() || match.fragment_of[d] < 0) ++of(detected[d].type).detected;
  const double nan = std::numeric_limits<double>::quiet_NaN();
  for (auto& s : scores) {
    double position = 0, height = 0, height_sq = 0;
    int heights = 0;
    for (std::size_t d = 0; d < detected.size(); ++d) {
      const int t = match.detection_to_truth[d];
      if (t < 0 || truth[t].type != s.type) continue;
      ++s.found;
      s.typed += detected[d].type == s.type;
      position += (detected[d].position - truth[t].position).norm();
      if (!std::isnan(truth[t].height_mm) && !std::isnan(detected[d].height_mm)) {
        const double e = detected[d].height_mm - truth[t].height_mm;
        height += e, height_sq += e * e, ++heights;
      }
    }
    s.precision = s.detected > 0 ? double(s.typed) / s.detected : (s.truth == 0 ? 1.0 : 0.0);
    s.recall = s.truth > 0 ? double(s.typed) / s.truth : 1.0;
    s.found_recall = s.truth > 0 ? double(s.found) / s.truth : 1.0;
    s.f1 = s.precision + s.recall > 0 ? 2 * s.precision * s.recall / (s.precision + s.recall) : 0.0;
    s.position_error_mean_m = s.found > 0 ? position / s.found : nan;
    s.height_error_mean_mm = heights > 0 ? height / heights : nan;
    s.height_error_rms_mm = heights > 0 ? std::sqrt(height_sq / heights) : nan;
  }
  return scores;
}

}  // namespace scanbench
