#include "core/Pose.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <sstream>

#include "core/AtomicFile.hpp"
#include "core/Error.hpp"

namespace scanbench {

struct TumTrajectoryWriter::Impl {
  AtomicOfstream file;
  explicit Impl(const std::string& path) : file(path) {}
};

TumTrajectoryWriter::TumTrajectoryWriter(const std::string& path, const std::string& comment)
    : impl_(std::make_unique<Impl>(path)) {
  auto& out = impl_->file.stream();
  out << "# " << (comment.empty() ? "trajectory" : comment) << "\n";
  out << "# timestamp tx ty tz qx qy qz qw\n";
}

TumTrajectoryWriter::~TumTrajectoryWriter() = default;

void TumTrajectoryWriter::add(double t_s, const Eigen::Isometry3d& T) {
  const Eigen::Quaterniond q(T.rotation());
  const Eigen::Vector3d t = T.translation();
  char line[256];
  std::snprintf(line, sizeof line, "%.6f %.9f %.9f %.9f %.9f %.9f %.9f %.9f\n", t_s, t.x(), t.y(), t.z(), q.x(),
                q.y(), q.z(), q.w());
  impl_->file.stream() << line;
}

void TumTrajectoryWriter::commit() { impl_->file.commit(); }

void writeTumTrajectory(const std::string& path, const Trajectory& trajectory,
                        const std::string& comment) {
  TumTrajectoryWriter writer(path, comment);
  for (const auto& p : trajectory) writer.add(p.t, p.T);
  writer.commit();
}

Trajectory readTumTrajectory(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw InputError(path + ": cannot open trajectory file");
  Trajectory trajectory;
  std::string line;
  int line_no = 0;
  while (std::getline(in, line)) {
    ++line_no;
    const auto first = line.find_first_not_of(" \t\r");
    if (first == std::string::npos || line[first] == '#') continue;
    std::istringstream ss(line);
    double v[8];
    for (double& x : v) {
      if (!(ss >> x))
        throw InputError(path + ":" + std::to_string(line_no) +
                         ": expected 'timestamp tx ty tz qx qy qz qw'");
    }
    Eigen::Quaterniond q(v[7], v[4], v[5], v[6]);
    if (std::abs(q.norm() - 1.0) > 1e-3)
      throw InputError(path + ":" + std::to_string(line_no) + ": quaternion is not unit length");
    TimedPose p;
    p.t = v[0];
    p.T.linear() = q.normalized().toRotationMatrix();
    p.T.translation() = Eigen::Vector3d(v[1], v[2], v[3]);
    trajectory.push_back(p);
  }
  return trajectory;
}

Eigen::Isometry3d interpolatePose(const Trajectory& trajectory, double t) {
  if (t <= trajectory.front().t) return trajectory.front().T;
  if (t >= trajectory.back().t) return trajectory.back().T;
  const auto it = std::lower_bound(trajectory.begin(), trajectory.end(), t,
                                   [](const TimedPose& p, double tt) { return p.t < tt; });
  const TimedPose& b = *it;
  const TimedPose& a = *(it - 1);
  const double s = (t - a.t) / (b.t - a.t);
  const Eigen::Quaterniond qa(a.T.rotation()), qb(b.T.rotation());
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = qa.slerp(s, qb).toRotationMatrix();
  T.translation() = (1.0 - s) * a.T.translation() + s * b.T.translation();
  return T;
}

Eigen::Isometry3d orthonormalized(const Eigen::Isometry3d& T) {
  Eigen::Isometry3d out = T;
  out.linear() = Eigen::Quaterniond(T.linear()).normalized().toRotationMatrix();
  return out;
}

Eigen::Isometry3d expTwist(const Eigen::Matrix<double, 6, 1>& omega_v) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  const Eigen::Vector3d w = omega_v.head<3>();
  const double angle = w.norm();
  if (angle > 1e-12) T.linear() = Eigen::AngleAxisd(angle, w / angle).toRotationMatrix();
  T.translation() = omega_v.tail<3>();
  return T;
}

Eigen::Matrix<double, 6, 1> logTwist(const Eigen::Isometry3d& T) {
  const Eigen::AngleAxisd aa(T.linear());
  Eigen::Matrix<double, 6, 1> v;
  v.head<3>() = aa.axis() * aa.angle();
  v.tail<3>() = T.translation();
  return v;
}

const TimedPose* nearestPose(const Trajectory& trajectory, double t, double max_dt_s) {
  auto it = std::lower_bound(trajectory.begin(), trajectory.end(), t,
                             [](const TimedPose& p, double tt) { return p.t < tt; });
  if (it != trajectory.begin() && (it == trajectory.end() || t - (it - 1)->t <= it->t - t)) --it;
  if (it == trajectory.end() || !(std::abs(it->t - t) <= max_dt_s)) return nullptr;
  return &*it;
}

}  // namespace scanbench
