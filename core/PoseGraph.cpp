#include "core/PoseGraph.hpp"

#include <ceres/ceres.h>

#include <Eigen/Cholesky>
#include <chrono>
#include <map>
#include <ostream>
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
  if (!(huber > 0) || max_iterations < 1 || !(gravity_mps2 > 0) || !(accel_tilt_sigma_rad > 0) ||
      !(gyro_bias_walk > 0) || !(accel_bias_walk >= 0) || !(edge_pitch_bias_sigma_rad >= 0)) {
    if (error)
      *error = "pose graph: huber, gravity_mps2, accel_tilt_sigma_rad, gyro_bias_walk > 0, accel_bias_walk and "
               "edge_pitch_bias_sigma_rad >= 0 and max_iterations >= 1 required";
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

  /// out = sqrt_info * Log(Z^-1 * (q, t)), (omega, v), first order; with `pitch_bias`, its
  /// pitch (omega's y) less that.
  template <typename T>
  void residual(const Eigen::Quaternion<T>& q, const Eigen::Matrix<T, 3, 1>& t, T* out,
                const T* pitch_bias = nullptr) const {
    const Eigen::Quaternion<T> qz_inv = q_z_inv.cast<T>();
    Eigen::Matrix<T, 6, 1> r;
    r.template head<3>() = T(2) * (qz_inv * q).vec();
    if (pitch_bias) r(1) += *pitch_bias;
    r.template tail<3>() = qz_inv * (t - t_z.cast<T>());
    Eigen::Map<Eigen::Matrix<T, 6, 1>>{out} = sqrt_info.cast<T>() * r;
  }
};

/// Z measures T_j^-1 * T_i (read with a pitch bias b, where given).
struct RelativeError : PoseMeasurement {
  template <typename T>
  void relative(const T* qi, const T* ti, const T* qj, const T* tj, const T* b, T* out) const {
    const Eigen::Map<const Eigen::Quaternion<T>> Qi(qi), Qj(qj);
    const Eigen::Map<const Eigen::Matrix<T, 3, 1>> Ti(ti), Tj(tj);
    const Eigen::Quaternion<T> qj_inv = Qj.conjugate();
    residual<T>(qj_inv * Qi, qj_inv * (Ti - Tj), out, b);
  }
  template <typename T>
  bool operator()(const T* qi, const T* ti, const T* qj, const T* tj, T* out) const {
    relative<T>(qi, ti, qj, tj, nullptr, out);
    return true;
  }
};

/// The same with the edge's group's pitch bias b, the residual's pitch less it.
struct BiasedRelativeError : RelativeError {
  template <typename T>
  bool operator()(const T* qi, const T* ti, const T* qj, const T* tj, const T* b, T* out) const {
    relative<T>(qi, ti, qj, tj, b, out);
    return true;
  }
};

/// A scalar's walk from one edge to the next, in stds.
struct ScalarWalk {
  double inv_sigma;
  template <typename T>
  bool operator()(const T* a, const T* b, T* out) const {
    out[0] = (b[0] - a[0]) * T(inv_sigma);
    return true;
  }
};

/// A scalar's prior: value / sigma.
struct ScalarPrior {
  double inv_sigma;
  template <typename T>
  bool operator()(const T* v, T* out) const {
    out[0] = v[0] * T(inv_sigma);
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

/// The accelerometer about pose i (PoseGraph::addGravity): the measured less the predicted
/// direction of the specific force, in stds.
struct GravityError {
  double h1, h2, g;
  Eigen::Vector3d f_dir, inv_sigma;
  template <typename T>
  bool operator()(const T* t_prev, const T* qi, const T* ti, const T* t_next, const T* up, const T* tilt,
                  const T* walk, T* out) const {
    using V3 = Eigen::Matrix<T, 3, 1>;
    const Eigen::Map<const V3> Tp(t_prev), Ti(ti), Tn(t_next), Up(up);
    V3 C = Eigen::Map<const V3>(tilt);
    C.x() += walk[0];  // the along-track tilt's walk since the first edge
    const V3 v1 = (Ti - Tp) / T(h1), v2 = (Tn - Ti) / T(h2);
    const V3 a = (v2 - v1) * T(2.0 / (h1 + h2));
    const V3 predicted = Eigen::Map<const Eigen::Quaternion<T>>(qi).conjugate() * (a + T(g) * Up);
    Eigen::Map<V3>{out} = (f_dir.cast<T>() - predicted / predicted.norm() - C).cwiseProduct(inv_sigma.cast<T>());
    return true;
  }
};

/// The gyroscope between two poses (PoseGraph::addGyro): Log(R_measured^T R_prev^T R_i) + db dt,
/// in stds.
struct GyroError {
  Eigen::Quaterniond q_measured_inv;
  double dt, inv_sigma;
  template <typename T>
  bool operator()(const T* q_prev, const T* q_i, const T* bias, T* out) const {
    const Eigen::Map<const Eigen::Quaternion<T>> Qp(q_prev), Qi(q_i);
    const Eigen::Quaternion<T> e = q_measured_inv.cast<T>() * (Qp.conjugate() * Qi);
    for (int k = 0; k < 3; ++k) out[k] = (T(2) * e.vec()[k] + bias[k] * T(dt)) * T(inv_sigma);
    return true;
  }
};

/// The bias's walk from one interval to the next, in stds.
struct BiasWalk {
  double inv_sigma;
  template <typename T>
  bool operator()(const T* a, const T* b, T* out) const {
    for (int k = 0; k < 3; ++k) out[k] = (b[k] - a[k]) * T(inv_sigma);
    return true;
  }
};

struct TiltPrior {
  double inv_sigma;
  template <typename T>
  bool operator()(const T* tilt, T* out) const {
    for (int k = 0; k < 3; ++k) out[k] = tilt[k] * T(inv_sigma);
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

void PoseGraph::addRelative(int i, int j, const Eigen::Isometry3d& T_j_i, const Information6& info,
                            RelativeSource source, int bias_group) {
  if (i < 0 || j < 0 || i >= size() || j >= size() || i == j)
    throw std::out_of_range("PoseGraph::addRelative: bad pose index");
  relative_.push_back({i, j, T_j_i, info, source, bias_group});
}

void PoseGraph::addAbsolute(int i, const Eigen::Isometry3d& T, const Information6& info) {
  if (i < 0 || i >= size()) throw std::out_of_range("PoseGraph::addAbsolute: bad pose index");
  absolute_.push_back({i, T, info});
}

void PoseGraph::addGravity(int prev, int i, int next, double t_prev, double t, double t_next,
                           const Eigen::Vector3d& f, const Eigen::Vector3d& sigma) {
  const double h1 = t - t_prev, h2 = t_next - t;
  for (int k : {prev, i, next})
    if (k < 0 || k >= size()) throw std::out_of_range("PoseGraph::addGravity: bad pose index");
  if (prev == i || next == i || prev == next || !(h1 > 0) || !(h2 > 0) || !(sigma.minCoeff() > 0) ||
      !f.allFinite())
    throw std::invalid_argument("PoseGraph::addGravity: three distinct poses, intervals > 0 and stds > 0 required");
  if (!gravity_.empty() && !(t > gravity_.back().t))
    throw std::invalid_argument("PoseGraph::addGravity: edges must be added in time order");
  gravity_.push_back({prev, i, next, t, h1, h2, f, sigma});
}

void PoseGraph::addGyro(int prev, int i, double t_prev, double t, const Eigen::Matrix3d& R_measured, double sigma_rad) {
  if (prev < 0 || i < 0 || prev >= size() || i >= size() || prev == i)
    throw std::out_of_range("PoseGraph::addGyro: bad pose index");
  if (!(t > t_prev) || !(sigma_rad > 0) || !R_measured.allFinite())
    throw std::invalid_argument("PoseGraph::addGyro: t > t_prev and sigma > 0 required");
  if (!gyro_.empty() && !(t_prev >= gyro_.back().t_prev))
    throw std::invalid_argument("PoseGraph::addGyro: intervals must be added in time order");
  gyro_.push_back({prev, i, t_prev, t, Eigen::Quaterniond(R_measured).normalized(), sigma_rad});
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
  ceres::EigenQuaternionManifold quaternion;
  ceres::SphereManifold<3> sphere;
  ceres::HuberLoss loss(options.huber);
  ceres::Solver::Options so;
  so.linear_solver_type = ceres::SPARSE_NORMAL_CHOLESKY;
  so.max_num_iterations = options.max_iterations;
  so.num_threads = 1;  // same answer on any machine
  so.logging_type = ceres::SILENT;
  // With gravity edges, converged: the long bends of a 100 m path cost little against them,
  // and Ceres's default tolerances (1e-6, 1e-8) stopped short (the 100 m rail survey: 6.85 mm
  // ATE at the defaults, 6.30 mm at 1e-12 for 7 more iterations). Without, the defaults are
  // within 0.01 mm of converged there (8.599 against 8.591 mm) and stay.
  if (!gravity_.empty() || !gyro_.empty()) so.function_tolerance = so.parameter_tolerance = 1e-12;
  PoseGraphSummary out;
  out.poses = size();
  out.relative_edges = static_cast<int>(relative_.size());
  out.absolute_edges = static_cast<int>(absolute_.size());
  out.gravity_edges = static_cast<int>(gravity_.size());
  out.gyro_edges = static_cast<int>(gyro_.size());
  const bool registrations = !relative_.empty() || !absolute_.empty() || !gyro_.empty();
  if (poses_.empty() || (!registrations && gravity_.empty())) {
    out.converged = true;
    out.solve_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    return out;
  }
  ceres::Problem problem(po);
  for (auto& p : poses_) {
    problem.AddParameterBlock(p.data(), 4, &quaternion);
    problem.AddParameterBlock(p.data() + 4, 3);
  }
  std::map<int, double> pitch_bias;  // per group, where solved for
  const bool biased = options.edge_pitch_bias_sigma_rad > 0 && !gravity_.empty();
  for (const RelativeEdge& e : relative_) {
    const PoseMeasurement z{Eigen::Quaterniond(e.T_j_i.rotation()).conjugate(), e.T_j_i.translation(),
                            sqrtInformation(e.information)};
    if (biased && e.bias_group >= 0) {
      double* b = &pitch_bias[e.bias_group];
      problem.AddResidualBlock(
          new ceres::AutoDiffCostFunction<BiasedRelativeError, 6, 4, 3, 4, 3, 1>(new BiasedRelativeError{{z}}), &loss,
          poses_[e.i].data(), poses_[e.i].data() + 4, poses_[e.j].data(), poses_[e.j].data() + 4, b);
      continue;
    }
    problem.AddResidualBlock(new ceres::AutoDiffCostFunction<RelativeError, 6, 4, 3, 4, 3>(new RelativeError{z}),
                             &loss, poses_[e.i].data(), poses_[e.i].data() + 4, poses_[e.j].data(),
                             poses_[e.j].data() + 4);
  }
  for (auto& [group, b] : pitch_bias) {
    problem.AddResidualBlock(new ceres::AutoDiffCostFunction<ScalarPrior, 1, 1>(
                                 new ScalarPrior{1.0 / options.edge_pitch_bias_sigma_rad}),
                             nullptr, &b);
    // Solved with the gravity edges only: alone, the registrations cannot tell a shared bias
    // from the track's own pitch.
    problem.SetParameterBlockConstant(&b);
  }
  for (const Absolute& e : absolute_) {
    auto* cost = new ceres::AutoDiffCostFunction<AbsoluteError, 6, 4, 3>(new AbsoluteError{{
        Eigen::Quaterniond(e.T.rotation()).conjugate(), e.T.translation(),
        sqrtInformation(e.information)}});
    problem.AddResidualBlock(cost, &loss, poses_[e.i].data(), poses_[e.i].data() + 4);
  }
  // The gyro's intervals, each with its bias correction, walking from one to the next.
  std::vector<Eigen::Vector3d> bias(gyro_.size(), Eigen::Vector3d::Zero());
  for (std::size_t k = 0; k < gyro_.size(); ++k) {
    const Gyro& e = gyro_[k];
    problem.AddResidualBlock(new ceres::AutoDiffCostFunction<GyroError, 3, 4, 4, 3>(
                                 new GyroError{e.q.conjugate(), e.t - e.t_prev, 1.0 / e.sigma}),
                             &loss, poses_[e.prev].data(), poses_[e.i].data(), bias[k].data());
    if (k > 0) {
      const double gap = std::max(1e-3, 0.5 * ((e.t + e.t_prev) - (gyro_[k - 1].t + gyro_[k - 1].t_prev)));
      problem.AddResidualBlock(new ceres::AutoDiffCostFunction<BiasWalk, 3, 3, 3>(
                                   new BiasWalk{1.0 / (options.gyro_bias_walk * std::sqrt(gap))}),
                               nullptr, bias[k - 1].data(), bias[k].data());
    }
  }
  for (int i : fixed_) {
    problem.SetParameterBlockConstant(poses_[i].data());
    problem.SetParameterBlockConstant(poses_[i].data() + 4);
  }
  std::vector<ceres::Solver::Summary> stages;
  const auto solve = [&] {
    stages.emplace_back();
    ceres::Solve(so, &problem, &stages.back());
  };
  // With gravity edges, the registrations are solved alone first and the gravity edges added
  // from there: from a chain's start, its pitch drift (tens of mrad over 100 m of rail) lies far
  // outside the robust loss's core for every gravity edge at once, and the solver would wander
  // along the trade of the map's 'up' against the accelerometer's tilt instead of converging
  // (on the 100 m rail survey: no convergence in 50 iterations, 109 to converge; from the
  // registrations' own solution the gravity edges start within a few stds).
  if (registrations) solve();
  Eigen::Vector3d up = Eigen::Vector3d::Zero(), tilt = Eigen::Vector3d::Zero();
  // The along-track tilt's walk from the first edge, one per edge (the first held at zero: the
  // tilt is the first edge's), or none.
  const bool walking = options.accel_bias_walk > 0;
  std::vector<double> walk(walking ? gravity_.size() : std::size_t(1), 0.0);
  if (!gravity_.empty()) {
    // The map's 'up' starts where the measured forces point on average (no tilt).
    for (const Gravity& e : gravity_) up += pose(e.i).linear() * e.f.normalized();
    up.normalize();
    problem.AddParameterBlock(up.data(), 3, &sphere);
    problem.AddResidualBlock(new ceres::AutoDiffCostFunction<TiltPrior, 3, 3>(
                                 new TiltPrior{1.0 / options.accel_tilt_sigma_rad}),
                             nullptr, tilt.data());
    for (std::size_t k = 0; k < gravity_.size(); ++k) {
      const Gravity& e = gravity_[k];
      // The direction's std: the force's over its length.
      auto* cost = new ceres::AutoDiffCostFunction<GravityError, 3, 3, 4, 3, 3, 3, 3, 1>(new GravityError{
          e.h1, e.h2, options.gravity_mps2, e.f.normalized(), (e.sigma / e.f.norm()).cwiseInverse()});
      double* w = &walk[walking ? k : 0];
      problem.AddResidualBlock(cost, &loss, poses_[e.prev].data() + 4, poses_[e.i].data(), poses_[e.i].data() + 4,
                               poses_[e.next].data() + 4, up.data(), tilt.data(), w);
      if (k == 0) problem.SetParameterBlockConstant(w);
      if (walking && k > 0) {
        const double dt = std::max(1e-3, e.t - gravity_[k - 1].t);
        problem.AddResidualBlock(new ceres::AutoDiffCostFunction<ScalarWalk, 1, 1, 1>(new ScalarWalk{
                                     options.gravity_mps2 / (options.accel_bias_walk * std::sqrt(dt))}),
                                 nullptr, &walk[k - 1], w);
      }
    }
    for (auto& [group, b] : pitch_bias) problem.SetParameterBlockVariable(&b);
    solve();
    for (const auto& [group, b] : pitch_bias) out.edge_pitch_bias.emplace_back(group, b);
    out.accel_tilt = tilt;
    out.up_in_map = up;
  }
  if (!bias.empty()) {
    out.gyro_bias_first = bias.front();
    out.gyro_bias_last = bias.back();
  }
  out.initial_cost = stages.front().initial_cost;
  out.final_cost = stages.back().final_cost;
  for (const auto& st : stages) out.iterations += static_cast<int>(st.iterations.size());
  out.converged = stages.back().termination_type == ceres::CONVERGENCE;
  out.solve_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  return out;
}

void PoseGraph::writeG2o(std::ostream& out) const {
  out << "# scanbench pose graph: " << poses_.size() << " poses, " << relative_.size() << " relative edges (written), "
      << absolute_.size() << " absolute, " << gravity_.size() << " gravity and " << gyro_.size()
      << " gyro edges (not written)\n";
  const auto old_precision = out.precision(17);
  for (std::size_t i = 0; i < poses_.size(); ++i) {
    const auto& p = poses_[i];
    out << "VERTEX_SE3:QUAT " << i << ' ' << p(4) << ' ' << p(5) << ' ' << p(6) << ' ' << p(0) << ' ' << p(1) << ' '
        << p(2) << ' ' << p(3) << '\n';
  }
  for (int i : fixed_) out << "FIX " << i << '\n';
  // The residual is (2 q_vec, t) of Z^-1 E: (omega, v) = M (t, q_vec), M = [0 2I; I 0], so g2o's
  // information is M^T info M.
  Information6 M = Information6::Zero();
  M.block<3, 3>(0, 3) = 2 * Eigen::Matrix3d::Identity();
  M.block<3, 3>(3, 0) = Eigen::Matrix3d::Identity();
  for (const RelativeEdge& e : relative_) {
    const Eigen::Quaterniond q(e.T_j_i.rotation());
    const Eigen::Vector3d& t = e.T_j_i.translation();
    out << "EDGE_SE3:QUAT " << e.j << ' ' << e.i << ' ' << t.x() << ' ' << t.y() << ' ' << t.z() << ' ' << q.x() << ' '
        << q.y() << ' ' << q.z() << ' ' << q.w();
    const Information6 g = M.transpose() * e.information * M;
    for (int r = 0; r < 6; ++r)
      for (int c = r; c < 6; ++c) out << ' ' << g(r, c);
    out << '\n';
  }
  out.precision(old_precision);
}

}  // namespace scanbench
