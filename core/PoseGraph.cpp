#include "core/PoseGraph.hpp"

#include <ceres/ceres.h>

#include <Eigen/Cholesky>
#include <chrono>
#include <stdexcept>

namespace scanbench {

Information6 bodyInformation(const Information6& H, const Eigen::Isometry3d& T_map_cart,
                             double rmse_m, double rmse_floor_m, double correlation) {
  // Left perturbation about the pose's position, (omega, v) in map axes, equals the right
  // perturbation (R^T omega, R^T v): xi = A delta with A = diag(R, R).
  Information6 A = Information6::Zero();
  A.block<3, 3>(0, 0) = T_map_cart.linear();
  A.block<3, 3>(3, 3) = T_map_cart.linear();
  const double sigma = std::max(rmse_m, rmse_floor_m);
  Information6 info = A.transpose() * H * A / (sigma * sigma * correlation);
  return 0.5 * (info + info.transpose());
}

bool PoseGraphOptions::IsValid(std::string* error) const {
  if (!(huber > 0) || max_iterations < 1) {
    if (error) *error = "pose graph: huber > 0 and max_iterations >= 1 required";
    return false;
  }
  return true;
}

Information6 sqrtInformation(const Information6& info) {
  const double floor = 1e-9 * std::max(1.0, info.diagonal().maxCoeff());
  const Information6 L = (info + floor * Information6::Identity()).llt().matrixL();
  return L.transpose();
}

namespace {

/// A measured pose Z with its information: the residual of an estimate (q, t) against it.
struct PoseMeasurement {
  Eigen::Quaterniond q_z_inv;
  Eigen::Vector3d t_z;
  Information6 sqrt_info;

  /// out = sqrt_info * Log(Z^-1 * (q, t)), (omega, v), first order.
  template <typename T>
  void residual(const Eigen::Quaternion<T>& q, const Eigen::Matrix<T, 3, 1>& t, T* out) const {
    const Eigen::Quaternion<T> qz_inv = q_z_inv.cast<T>();
    Eigen::Matrix<T, 6, 1> r;
    r.template head<3>() = T(2) * (qz_inv * q).vec();
    r.template tail<3>() = qz_inv * (t - t_z.cast<T>());
    Eigen::Map<Eigen::Matrix<T, 6, 1>>{out} = sqrt_info.cast<T>() * r;
  }
};

/// Z measures T_j^-1 * T_i.
struct RelativeError : PoseMeasurement {
  template <typename T>
  bool operator()(const T* qi, const T* ti, const T* qj, const T* tj, T* out) const {
    const Eigen::Map<const Eigen::Quaternion<T>> Qi(qi), Qj(qj);
    const Eigen::Map<const Eigen::Matrix<T, 3, 1>> Ti(ti), Tj(tj);
    const Eigen::Quaternion<T> qj_inv = Qj.conjugate();
    residual<T>(qj_inv * Qi, qj_inv * (Ti - Tj), out);
    return true;
  }
};

/// Z measures T_i.
struct AbsoluteError : PoseMeasurement {
  template <typename T>
  bool operator()(const T* qi, const T* ti, T* out) const {
    residual<T>(Eigen::Map<const Eigen::Quaternion<T>>(qi), Eigen::Map<const Eigen::Matrix<T, 3, 1>>(ti), out);
    return true;
  }
};

}  // namespace

int PoseGraph::addPose(const Eigen::Isometry3d& T) {
  Eigen::Matrix<double, 7, 1> p;
  p.head<4>() = Eigen::Quaterniond(T.rotation()).normalized().coeffs();
  p.tail<3>() = T.translation();
  poses_.push_back(p);
  return size() - 1;
}

void PoseGraph::addRelative(int i, int j, const Eigen::Isometry3d& T_j_i, const Information6& info) {
  if (i < 0 || j < 0 || i >= size() || j >= size() || i == j)
    throw std::out_of_range("PoseGraph::addRelative: bad pose index");
  relative_.push_back({i, j, T_j_i, info});
}

void PoseGraph::addAbsolute(int i, const Eigen::Isometry3d& T, const Information6& info) {
  if (i < 0 || i >= size()) throw std::out_of_range("PoseGraph::addAbsolute: bad pose index");
  absolute_.push_back({i, T, info});
}

void PoseGraph::fix(int i) {
  if (i < 0 || i >= size()) throw std::out_of_range("PoseGraph::fix: bad pose index");
  fixed_.push_back(i);
}

Eigen::Isometry3d PoseGraph::pose(int i) const {
  const auto& p = poses_.at(i);
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = Eigen::Quaterniond(p.head<4>()).normalized().toRotationMatrix();
  T.translation() = p.tail<3>();
  return T;
}

PoseGraphSummary PoseGraph::optimize(const PoseGraphOptions& options) {
  std::string error;
  if (!options.IsValid(&error)) throw std::invalid_argument(error);
  const auto t0 = std::chrono::steady_clock::now();
  ceres::Problem::Options po;
  po.manifold_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  po.loss_function_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  ceres::Problem problem(po);
  ceres::EigenQuaternionManifold quaternion;
  ceres::HuberLoss loss(options.huber);
  for (auto& p : poses_) {
    problem.AddParameterBlock(p.data(), 4, &quaternion);
    problem.AddParameterBlock(p.data() + 4, 3);
  }
  for (const Relative& e : relative_) {
    auto* cost = new ceres::AutoDiffCostFunction<RelativeError, 6, 4, 3, 4, 3>(new RelativeError{{
        Eigen::Quaterniond(e.T_j_i.rotation()).conjugate(), e.T_j_i.translation(),
        sqrtInformation(e.information)}});
    problem.AddResidualBlock(cost, &loss, poses_[e.i].data(), poses_[e.i].data() + 4,
                             poses_[e.j].data(), poses_[e.j].data() + 4);
  }
  for (const Absolute& e : absolute_) {
    auto* cost = new ceres::AutoDiffCostFunction<AbsoluteError, 6, 4, 3>(new AbsoluteError{{
        Eigen::Quaterniond(e.T.rotation()).conjugate(), e.T.translation(),
        sqrtInformation(e.information)}});
    problem.AddResidualBlock(cost, &loss, poses_[e.i].data(), poses_[e.i].data() + 4);
  }
  for (int i : fixed_) {
    problem.SetParameterBlockConstant(poses_[i].data());
    problem.SetParameterBlockConstant(poses_[i].data() + 4);
  }
  ceres::Solver::Options so;
  so.linear_solver_type = ceres::SPARSE_NORMAL_CHOLESKY;
  so.max_num_iterations = options.max_iterations;
  so.num_threads = 1;  // same answer on any machine
  so.logging_type = ceres::SILENT;
  so.minimizer_progress_to_stdout = false;
  ceres::Solver::Summary summary;
  PoseGraphSummary out;
  out.poses = size();
  out.relative_edges = static_cast<int>(relative_.size());
  out.absolute_edges = static_cast<int>(absolute_.size());
  if (!poses_.empty() && (!relative_.empty() || !absolute_.empty())) {
    ceres::Solve(so, &problem, &summary);
    out.initial_cost = summary.initial_cost;
    out.final_cost = summary.final_cost;
    out.iterations = static_cast<int>(summary.iterations.size());
    out.converged = summary.termination_type == ceres::CONVERGENCE;
  } else {
    out.converged = true;
  }
  out.solve_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  return out;
}

}  // namespace scanbench
