#include "core/ExtrinsicCalibration.hpp"

#include <ceres/ceres.h>
#include <ceres/rotation.h>

#include <Eigen/Eigenvalues>
#include <Eigen/SparseCholesky>
#include <Eigen/SparseCore>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <optional>
#include <map>
#include <stdexcept>
#include <tuple>

#include "core/Error.hpp"
#include "core/FrameSource.hpp"
#include "core/Pipeline.hpp"

namespace scanbench {

bool ExtrinsicRefinementOptions::IsValid(std::string* error) const {
  const auto fail = [error](const std::string& what) {
    if (error) *error = "extrinsic refinement: " + what;
    return false;
  };
  if (!(prior_rotation_deg > 0) || !(prior_translation_mm > 0)) return fail("the prior's std must be > 0");
  if (!(heading_sigma_mm_per_m >= 0) || !(heading_vertical_sigma_mm_per_m >= 0) || !(heading_sigma_floor_mm > 0) ||
      !(heading_roll_lever_m >= 0))
    return fail("heading std: per metre >= 0 and floor > 0 required");
  if (!(odometry_sigma_fraction >= 0) || !(odometry_sigma_floor_mm > 0))
    return fail("odometry std: fraction >= 0 and floor > 0 required");
  if (!(huber > 0) || max_iterations < 1) return fail("huber > 0 and max_iterations >= 1 required");
  if (!(min_information_gain >= 0)) return fail("min_information_gain must be >= 0");
  if (!(ground_sigma_deg > 0) || !(ground_height_sigma_mm > 0)) return fail("the ground's std must be > 0");
  return true;
}

bool ExtrinsicCalibrationOptions::IsValid(std::string* error) const {
  if (gap < 1 || step < 1 || max_passes < 1 || !(pass_tolerance_deg > 0) || !(pass_tolerance_mm > 0)) {
    if (error) *error = "extrinsic calibration: gap, step and max_passes >= 1 and pass tolerances > 0 required";
    return false;
  }
  return refine.IsValid(error);
}

namespace {

/// A 6-vector (rotation vector, translation) as a rotation matrix (column-major) and vector.
template <typename T>
void toTransform(const T* p, Eigen::Matrix<T, 3, 3>& R, Eigen::Matrix<T, 3, 1>& t) {
  ceres::AngleAxisToRotationMatrix(p, R.data());
  t << p[3], p[4], p[5];
}

/// A camera's measured motion Z against the estimate X^-1 M X, X = Exp(d) X_nominal (d on the
/// cart side): sqrt_info * (Log of the rotation of Z^-1 E, its translation).
struct CameraMotionError {
  Eigen::Matrix3d R_nominal;
  Eigen::Vector3d t_nominal;
  Eigen::Matrix3d R_z;
  Eigen::Vector3d t_z;
  Information6 sqrt_info;

  template <typename T>
  bool operator()(const T* d, const T* m, T* out) const {
    using M3 = Eigen::Matrix<T, 3, 3>;
    using V3 = Eigen::Matrix<T, 3, 1>;
    M3 R_d, R_m;
    V3 t_d, t_m;
    toTransform(d, R_d, t_d);
    toTransform(m, R_m, t_m);
    const M3 R_x = R_d * R_nominal.cast<T>();
    const V3 t_x = t_nominal.cast<T>() + t_d;
    const M3 R_e = R_x.transpose() * R_m * R_x;
    const V3 t_e = R_x.transpose() * (R_m * t_x + t_m - t_x);
    const M3 R_r = R_z.transpose().cast<T>() * R_e;
    Eigen::Matrix<T, 6, 1> r;
    ceres::RotationMatrixToAngleAxis(R_r.data(), r.data());
    r.template tail<3>() = R_z.transpose().cast<T>() * (t_e - t_z.cast<T>());
    Eigen::Map<Eigen::Matrix<T, 6, 1>>{out} = sqrt_info.cast<T>() * r;
    return true;
  }
};

/// The rig's motion along its heading half-way through it (x rotated by half the motion's
/// rotation): the offset across it, and, with the odometry, the distance along it.
struct HeadingError {
  double inv_sigma_across;   ///< horizontally
  double inv_sigma_vertical;
  double odometry_m;  ///< NaN: none
  double inv_sigma_along;

  template <typename T>
  bool operator()(const T* m, T* out) const {
    const T half[3] = {T(0.5) * m[0], T(0.5) * m[1], T(0.5) * m[2]};
    const T x[3] = {T(1), T(0), T(0)};
    T u[3];
    ceres::AngleAxisRotatePoint(half, x, u);
    const T along = u[0] * m[3] + u[1] * m[4] + u[2] * m[5];
    for (int k = 0; k < 3; ++k) out[k] = (m[3 + k] - along * u[k]) * T(k == 2 ? inv_sigma_vertical : inv_sigma_across);
    out[3] = std::isnan(odometry_m) ? T(0) : (along - T(odometry_m)) * T(inv_sigma_along);
    return true;
  }
};

/// A camera's ground plane normal (its own axes) through X = Exp(d) X_nominal: its y in the
/// cart's axes, zero for a plane level across the cart. Only across: along the track the ground
/// under a camera slopes against the cart wherever the cant changes (a curve's transition
/// twists the track), and the motion observes the pitch far better anyway.
struct GroundNormalError {
  Eigen::Vector3d n_nominal;  ///< R_nominal n
  double inv_sigma;
  template <typename T>
  bool operator()(const T* d, T* out) const {
    const T n[3] = {T(n_nominal.x()), T(n_nominal.y()), T(n_nominal.z())};
    T r[3];
    ceres::AngleAxisRotatePoint(d, n, r);
    out[0] = r[1] * T(inv_sigma);
    return true;
  }
};

/// Two cameras' ground in one frame at one height: the cart-z of each plane's centroid.
struct GroundHeightError {
  Eigen::Vector3d p_a, p_b;  ///< R_nominal p (about the camera) of each
  Eigen::Vector3d t_a, t_b;  ///< t_nominal of each
  double inv_sigma;
  template <typename T>
  bool operator()(const T* da, const T* db, T* out) const {
    const T pa[3] = {T(p_a.x()), T(p_a.y()), T(p_a.z())}, pb[3] = {T(p_b.x()), T(p_b.y()), T(p_b.z())};
    T ra[3], rb[3];
    ceres::AngleAxisRotatePoint(da, pa, ra);
    ceres::AngleAxisRotatePoint(db, pb, rb);
    out[0] = ((ra[2] + T(t_a.z()) + da[5]) - (rb[2] + T(t_b.z()) + db[5])) * T(inv_sigma);
    return true;
  }
};

/// The correction's prior: zero, with its std.
struct PriorError {
  double inv_sigma_rotation, inv_sigma_translation;
  template <typename T>
  bool operator()(const T* d, T* out) const {
    for (int k = 0; k < 3; ++k) out[k] = d[k] * T(inv_sigma_rotation);
    for (int k = 3; k < 6; ++k) out[k] = d[k] * T(inv_sigma_translation);
    return true;
  }
};

using Vec6 = Eigen::Matrix<double, 6, 1>;

/// Rows A of weights on the cameras' corrections stacked: residual A [d_0; d_1; ...].
class LinearHold : public ceres::CostFunction {
 public:
  LinearHold(Eigen::MatrixXd A, int cameras) : A_(std::move(A)) {
    set_num_residuals(static_cast<int>(A_.rows()));
    for (int c = 0; c < cameras; ++c) mutable_parameter_block_sizes()->push_back(6);
  }
  bool Evaluate(double const* const* p, double* residuals, double** jacobians) const override {
    const int cameras = static_cast<int>(A_.cols()) / 6;
    Eigen::Map<Eigen::VectorXd> r(residuals, A_.rows());
    r.setZero();
    for (int c = 0; c < cameras; ++c) {
      r += A_.middleCols<6>(6 * c) * Eigen::Map<const Vec6>(p[c]);
      if (jacobians && jacobians[c])
        Eigen::Map<Eigen::Matrix<double, Eigen::Dynamic, 6, Eigen::RowMajor>>(jacobians[c], A_.rows(), 6) =
            A_.middleCols<6>(6 * c);
    }
    return true;
  }

 private:
  Eigen::MatrixXd A_;
};

/// The corrections' joint covariance at the solution (the loss applied): their block of the
/// inverse of J^T J, by a sparse factorisation (the motions are many). nullopt if singular.
std::optional<Eigen::MatrixXd> correctionCovariance(ceres::Problem& problem, const std::vector<double*>& motions,
                                                    const std::vector<double*>& corrections) {
  ceres::Problem::EvaluateOptions eo;
  eo.parameter_blocks = motions;
  eo.parameter_blocks.insert(eo.parameter_blocks.end(), corrections.begin(), corrections.end());
  eo.apply_loss_function = true;
  eo.num_threads = 1;
  ceres::CRSMatrix J;
  if (!problem.Evaluate(eo, nullptr, nullptr, nullptr, &J)) return std::nullopt;
  std::vector<Eigen::Triplet<double>> entries;
  entries.reserve(J.values.size());
  for (int r = 0; r < J.num_rows; ++r)
    for (int k = J.rows[r]; k < J.rows[r + 1]; ++k) entries.emplace_back(r, J.cols[k], J.values[k]);
  Eigen::SparseMatrix<double> Js(J.num_rows, J.num_cols);
  Js.setFromTriplets(entries.begin(), entries.end());
  const Eigen::SparseMatrix<double> H = Js.transpose() * Js;
  const Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>> ldlt(H);
  if (ldlt.info() != Eigen::Success) return std::nullopt;
  const int n = 6 * static_cast<int>(corrections.size());
  Eigen::MatrixXd rhs = Eigen::MatrixXd::Zero(J.num_cols, n);
  rhs.bottomRows(n).setIdentity();
  const Eigen::MatrixXd X = ldlt.solve(rhs);
  if (!X.allFinite()) return std::nullopt;
  const Eigen::MatrixXd C = X.bottomRows(n);
  return Eigen::MatrixXd(0.5 * (C + C.transpose()));
}

Vec6 toVector(const Eigen::Isometry3d& T) {
  Vec6 v;
  const Eigen::AngleAxisd aa(T.linear());
  v.head<3>() = aa.axis() * aa.angle();
  v.tail<3>() = T.translation();
  return v;
}

}  // namespace

ExtrinsicRefinement refineExtrinsics(const std::vector<Eigen::Isometry3d>& nominal,
                                     const std::vector<RigMotion>& motions,
                                     const std::vector<CameraMotion>& camera_motions,
                                     const ExtrinsicRefinementOptions& options,
                                     const std::vector<GroundPlane>& ground,
                                     const std::vector<Eigen::Matrix<double, 6, 1>>& start) {
  std::string error;
  if (!options.IsValid(&error)) throw std::invalid_argument(error);
  for (const CameraMotion& c : camera_motions)
    if (c.motion < 0 || c.motion >= int(motions.size()) || c.camera < 0 || c.camera >= int(nominal.size()))
      throw std::invalid_argument("refineExtrinsics: a camera motion names no rig motion or camera");
  for (const GroundPlane& g : ground)
    if (g.camera < 0 || g.camera >= int(nominal.size()))
      throw std::invalid_argument("refineExtrinsics: a ground plane names no camera");
  ceres::Problem::Options po;
  po.loss_function_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  ceres::Problem problem(po);
  ceres::HuberLoss loss(options.huber);
  if (!start.empty() && start.size() != nominal.size())
    throw std::invalid_argument("refineExtrinsics: one start correction per camera required");
  std::vector<Vec6> d = start.empty() ? std::vector<Vec6>(nominal.size(), Vec6::Zero()) : start;
  std::vector<Vec6> m(motions.size());
  std::vector<int> used(nominal.size(), 0);
  for (std::size_t k = 0; k < motions.size(); ++k) m[k] = toVector(motions[k].T_cartI_cartJ);
  const double deg = M_PI / 180;
  for (auto& dc : d)
    problem.AddResidualBlock(new ceres::AutoDiffCostFunction<PriorError, 6, 6>(new PriorError{
                                 1.0 / (options.prior_rotation_deg * deg), 1e3 / options.prior_translation_mm}),
                             nullptr, dc.data());
  std::vector<bool> observed(motions.size(), false);
  for (const CameraMotion& c : camera_motions) {
    const Eigen::Isometry3d& X = nominal[c.camera];
    auto* cost = new ceres::AutoDiffCostFunction<CameraMotionError, 6, 6, 6>(new CameraMotionError{
        X.linear(), X.translation(), c.T_camI_camJ.linear(), c.T_camI_camJ.translation(),
        sqrtInformation(c.information)});
    problem.AddResidualBlock(cost, &loss, d[c.camera].data(), m[c.motion].data());
    observed[c.motion] = true;
    ++used[c.camera];
  }
  for (std::size_t k = 0; k < motions.size(); ++k) {
    if (!observed[k]) continue;
    const double odo = motions[k].odometry_m;
    const double distance = std::isnan(odo) ? motions[k].T_cartI_cartJ.translation().norm() : std::abs(odo);
    const double sigma_along =
        std::isnan(odo) ? 1.0 : options.odometry_sigma_fraction * distance + options.odometry_sigma_floor_mm * 1e-3;
    const double roll = std::abs(toVector(motions[k].T_cartI_cartJ).x());  // about the cart's x
    const auto sigma = [&](double per_m) {
      return std::max(per_m * distance, options.heading_sigma_floor_mm) * 1e-3 + options.heading_roll_lever_m * roll;
    };
    problem.AddResidualBlock(new ceres::AutoDiffCostFunction<HeadingError, 4, 6>(new HeadingError{
                                 1.0 / sigma(options.heading_sigma_mm_per_m),
                                 1.0 / sigma(options.heading_vertical_sigma_mm_per_m), odo, 1.0 / sigma_along}),
                             nullptr, m[k].data());
  }
  // The ground: each plane level across the cart, and the first camera's and each other's of
  // one frame at one height.
  std::map<int, const GroundPlane*> first_in_frame;
  for (const GroundPlane& g : ground) {
    const Eigen::Isometry3d& X = nominal[g.camera];
    problem.AddResidualBlock(new ceres::AutoDiffCostFunction<GroundNormalError, 1, 6>(new GroundNormalError{
                                 X.linear() * g.normal, 1.0 / (options.ground_sigma_deg * deg)}),
                             &loss, d[g.camera].data());
    auto [it, first] = first_in_frame.emplace(g.frame, &g);
    if (first || it->second->camera == g.camera) continue;
    const GroundPlane& a = *it->second;
    const Eigen::Isometry3d& Xa = nominal[a.camera];
    problem.AddResidualBlock(new ceres::AutoDiffCostFunction<GroundHeightError, 1, 6, 6>(new GroundHeightError{
                                 Xa.linear() * a.point, X.linear() * g.point, Xa.translation(), X.translation(),
                                 1e3 / options.ground_height_sigma_mm}),
                             &loss, d[a.camera].data(), d[g.camera].data());
  }
  // The rig motions are eliminated first: the reduced system is the cameras' corrections alone.
  auto* ordering = new ceres::ParameterBlockOrdering;
  for (std::size_t k = 0; k < motions.size(); ++k)
    if (observed[k]) ordering->AddElementToGroup(m[k].data(), 0);
  for (auto& dc : d) ordering->AddElementToGroup(dc.data(), 1);
  ceres::Solver::Options so;
  so.linear_solver_type = ceres::DENSE_SCHUR;
  so.linear_solver_ordering.reset(ordering);
  so.max_num_iterations = options.max_iterations;
  so.num_threads = 1;  // same answer on any machine
  so.logging_type = ceres::SILENT;
  so.function_tolerance = 1e-12;
  so.parameter_tolerance = 1e-12;
  ceres::Solver::Summary summary;
  ceres::Solve(so, &problem, &summary);

  ExtrinsicRefinement out;
  out.rig_motions = static_cast<int>(std::count(observed.begin(), observed.end(), true));
  out.initial_cost = summary.initial_cost;
  out.iterations = static_cast<int>(summary.iterations.size());
  // The corrections' joint covariance, and the information the run adds to the prior's, in
  // units of the prior (whitened): a direction with gain g has its std cut by sqrt(1 + g).
  const int n = 6 * static_cast<int>(nominal.size());
  std::vector<double*> motion_blocks;
  for (std::size_t k = 0; k < motions.size(); ++k)
    if (observed[k]) motion_blocks.push_back(m[k].data());
  std::vector<double*> correction_blocks;
  for (auto& dc : d) correction_blocks.push_back(dc.data());
  const std::optional<Eigen::MatrixXd> C = correctionCovariance(problem, motion_blocks, correction_blocks);
  Eigen::VectorXd prior_sd(n);
  for (int c = 0; c < n / 6; ++c)
    prior_sd.segment<6>(6 * c) << Eigen::Vector3d::Constant(options.prior_rotation_deg * deg),
        Eigen::Vector3d::Constant(options.prior_translation_mm * 1e-3);
  Eigen::MatrixXd hold;  // rows: the directions held at the nominal, whitened
  Eigen::VectorXd observed_fraction = Eigen::VectorXd::Zero(n);  // of each axis's whitened unit vector
  if (C) {
    const Eigen::MatrixXd Cw = prior_sd.asDiagonal().inverse() * *C * prior_sd.asDiagonal().inverse();
    const Eigen::MatrixXd gain = Cw.inverse() - Eigen::MatrixXd::Identity(n, n);
    const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(0.5 * (gain + gain.transpose()));
    for (int k = 0; k < n; ++k) {
      const Eigen::VectorXd v = es.eigenvectors().col(k);
      if (es.eigenvalues()(k) < options.min_information_gain) {
        hold.conservativeResize(hold.rows() + 1, n);
        hold.row(hold.rows() - 1) = v.transpose() * prior_sd.asDiagonal().inverse();
      } else {
        observed_fraction += v.cwiseProduct(v);
      }
    }
  } else {
    // No covariance, no test of what the run observes: nothing moves.
    hold = prior_sd.asDiagonal().inverse();
  }
  out.observed_directions = n - static_cast<int>(hold.rows());
  // Solved again with those directions held: the run moves only what it observes.
  std::optional<ceres::ResidualBlockId> hold_block;
  if (hold.rows() > 0) {
    hold_block = problem.AddResidualBlock(new LinearHold(1e6 * hold, static_cast<int>(nominal.size())), nullptr,
                                          correction_blocks);
    ceres::Solve(so, &problem, &summary);
    out.iterations += static_cast<int>(summary.iterations.size());
  }
  out.converged = summary.termination_type == ceres::CONVERGENCE;
  out.final_cost = summary.final_cost;
  if (hold_block) {  // the problem's own cost, without the hold's
    double held = 0;
    problem.EvaluateResidualBlock(*hold_block, false, &held, nullptr, nullptr);
    out.final_cost -= held;
  }
  std::vector<Vec6> sigma(nominal.size(), Vec6::Constant(std::numeric_limits<double>::quiet_NaN()));
  if (C)
    for (std::size_t c = 0; c < nominal.size(); ++c)
      sigma[c] = C->block<6, 6>(6 * c, 6 * c).diagonal().cwiseMax(0.0).cwiseSqrt();
  for (std::size_t c = 0; c < nominal.size(); ++c) {
    ExtrinsicEstimate e;
    e.correction = d[c];
    e.sigma = sigma[c];
    e.motions = used[c];
    e.observed = observed_fraction.segment<6>(6 * int(c));
    const double angle = d[c].head<3>().norm();
    const Eigen::Matrix3d R_d =
        angle > 0 ? Eigen::AngleAxisd(angle, d[c].head<3>() / angle).toRotationMatrix() : Eigen::Matrix3d::Identity();
    e.T_cart_cam.linear() = R_d * nominal[c].linear();
    e.T_cart_cam.translation() = nominal[c].translation() + d[c].tail<3>();
    out.cameras.push_back(e);
  }
  return out;
}

namespace {

/// The plane through `points` (centroid, normal: the smallest principal axis).
std::pair<Eigen::Vector3d, Eigen::Vector3d> fitPlane(const std::vector<Eigen::Vector3d>& points) {
  Eigen::Vector3d c = Eigen::Vector3d::Zero();
  for (const auto& p : points) c += p;
  c /= double(points.size());
  Eigen::Matrix3d S = Eigen::Matrix3d::Zero();
  for (const auto& p : points) S += (p - c) * (p - c).transpose();
  return {c, Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(S).eigenvectors().col(0)};
}

/// A registration's information without the directions its geometry left to the start
/// (IcpOptions::min_information, per correspondence): there the pose is the start's, which came
/// from the nominal extrinsics, and would pull the refinement back to them.
Information6 geometryOnly(const RegistrationResult& r, const IcpOptions& icp) {
  if (r.correspondences <= 0) return Information6::Zero();
  const Eigen::SelfAdjointEigenSolver<Information6> es(r.H);
  Information6 H = Information6::Zero();
  for (int k = 0; k < 6; ++k)
    if (es.eigenvalues()(k) >= icp.min_information * r.correspondences)
      H += es.eigenvalues()(k) * es.eigenvectors().col(k) * es.eigenvectors().col(k).transpose();
  return H;
}

}  // namespace

std::optional<GroundPlane> findGroundPlane(const OrganizedCloud& cloud, const Eigen::Isometry3d& T_cart_cam,
                                           double min_depth_m, int min_points) {
  const Eigen::Matrix3d R = T_cart_cam.linear();
  const double cos_max = std::cos(15.0 * M_PI / 180);
  std::vector<Eigen::Vector3d> candidates;
  std::vector<double> z;
  for (std::size_t i = 0; i < cloud.points.size(); ++i) {
    if (!cloud.planar[i]) continue;
    if (std::abs((R * cloud.normals[i].cast<double>()).z()) < cos_max) continue;
    const Eigen::Vector3d p = cloud.points[i].cast<double>();
    const double zc = (R * p + T_cart_cam.translation()).z();
    if (zc > -min_depth_m) continue;
    candidates.push_back(p);
    z.push_back(zc);
  }
  if (int(candidates.size()) < min_points) return std::nullopt;
  // The densest 1 cm layer (two 5 mm bins); the first fit takes the points within 1 cm of its
  // middle.
  const double bin = 0.005, z_min = *std::min_element(z.begin(), z.end());
  std::vector<int> count(std::size_t((-min_depth_m - z_min) / bin) + 2, 0);
  for (double v : z) ++count[std::size_t((v - z_min) / bin)];
  std::size_t best = 0;
  for (std::size_t k = 0; k + 1 < count.size(); ++k)
    if (count[k] + count[k + 1] > count[best] + count[best + 1]) best = k;
  const double z0 = z_min + double(best + 1) * bin;
  std::vector<Eigen::Vector3d> in;
  for (std::size_t i = 0; i < candidates.size(); ++i)
    if (std::abs(z[i] - z0) < 0.01) in.push_back(candidates[i]);
  if (int(in.size()) < min_points) return std::nullopt;
  // Refitted twice to the points within 4 mm of the plane.
  auto [c, n] = fitPlane(in);
  for (int pass = 0; pass < 2; ++pass) {
    in.clear();
    for (const auto& p : candidates)
      if (std::abs(n.dot(p - c)) < 0.004) in.push_back(p);
    if (int(in.size()) < min_points) return std::nullopt;
    std::tie(c, n) = fitPlane(in);
  }
  GroundPlane g;
  g.normal = (R * n).z() < 0 ? Eigen::Vector3d(-n) : n;
  g.point = c;
  g.points = static_cast<int>(in.size());
  return g;
}

ExtrinsicCalibrationResult calibrateExtrinsics(const FrameSource& source, const ExtrinsicCalibrationOptions& options,
                                               const NormalOptions& normals, const IcpOptions& icp,
                                               const std::function<void(std::size_t, std::size_t)>& progress) {
  const auto started = std::chrono::steady_clock::now();
  std::string error;
  if (!options.IsValid(&error) || !icp.IsValid(&error)) throw std::invalid_argument(error);
  const RigCalibration& calibration = source.calibration();
  const std::size_t cameras = calibration.cameras.size();
  const std::size_t frames = source.size();
  if (frames <= std::size_t(options.gap))
    throw InputError(std::to_string(frames) + " rig frames, too few for a gap of " + std::to_string(options.gap));
  std::vector<Eigen::Isometry3d> nominal;
  for (const auto& c : calibration.cameras) nominal.push_back(c.T_cart_cam);
  const WheelOdometry* odometry = options.use_odometry ? source.odometry() : nullptr;
  struct Prepared {
    RigView view;
    double t = 0;  ///< on the cart's clock
  };
  std::map<std::size_t, Prepared> prepared;
  const auto frameAt = [&](std::size_t k, const std::vector<Eigen::Isometry3d>& extrinsics) -> const Prepared& {
    auto it = prepared.find(k);
    if (it == prepared.end()) {
      const RigFrame rig = source.read(k);
      Prepared p;
      if (!rig.frames.empty()) {
        p.t = rig.frames.front().t - calibration.cameras.at(rig.frames.front().camera).clock_offset_s;
        p.view = makeRigView(rig, calibration, normals);
        for (std::size_t c = 0; c < p.view.clouds.size(); ++c) p.view.T_cart_cam[c] = extrinsics.at(p.view.cameras[c]);
      }
      it = prepared.emplace(k, std::move(p)).first;
    }
    return it->second;
  };
  // A camera's cloud as a view of its own: the camera is its own cart.
  const auto alone = [](const RigView& v, std::size_t k) {
    RigView one;
    one.append(v, k, Eigen::Isometry3d::Identity());
    return one;
  };
  ExtrinsicCalibrationResult result;
  // Each pass registers every pair from the last pass's extrinsics (the first: the nominal),
  // since the camera motions' starts and the joint registration depend on them; the prior
  // stays the nominal's.
  std::vector<Eigen::Isometry3d> current = nominal;
  std::vector<Eigen::Matrix<double, 6, 1>> correction(cameras, Eigen::Matrix<double, 6, 1>::Zero());
  const std::size_t total = (frames - 1 - std::size_t(options.gap)) / std::size_t(options.step) + 1;
  for (int pass = 0; pass < options.max_passes; ++pass) {
    std::vector<RigMotion> motions;
    std::vector<CameraMotion> camera_motions;
    std::vector<GroundPlane> ground;
    result.pairs = result.pairs_skipped = result.pairs_failed = result.camera_motions = result.camera_motions_failed = 0;
    prepared.clear();
    std::optional<Eigen::Isometry3d> last;  // the last pair's motion: the start without odometry
    std::size_t opened = 0;
    for (std::size_t i = 0; i + std::size_t(options.gap) < frames; i += std::size_t(options.step), ++opened) {
      if (progress) progress(std::size_t(pass) * total + opened, std::size_t(options.max_passes) * total);
      prepared.erase(prepared.begin(), prepared.lower_bound(i));
      const Prepared& a = frameAt(i, current);
      const Prepared& b = frameAt(i + std::size_t(options.gap), current);
      // The cameras both frames hold (cameras at their own frame rates: not every rig frame
      // holds every camera), each frame's in camera order.
      RigView sa, sb;
      for (std::size_t ka = 0; ka < a.view.clouds.size(); ++ka)
        for (std::size_t kb = 0; kb < b.view.clouds.size(); ++kb)
          if (a.view.cameras[ka] == b.view.cameras[kb]) {
            sa.append(a.view, ka);
            sb.append(b.view, kb);
          }
      if (sa.clouds.empty()) {
        ++result.pairs_skipped;
        continue;
      }
      ++result.pairs;
      if (options.ground_plane)
        for (std::size_t k = 0; k < a.view.clouds.size(); ++k)
          if (auto g = findGroundPlane(a.view.clouds[k], current.at(a.view.cameras[k]))) {
            g->frame = static_cast<int>(i);
            g->camera = a.view.cameras[k];
            ground.push_back(*g);
          }
      RigMotion motion;
      Eigen::Isometry3d start = last.value_or(Eigen::Isometry3d::Identity());
      if (odometry) {
        const auto d0 = odometry->at(a.t), d1 = odometry->at(b.t);
        if (d0 && d1) {
          motion.odometry_m = *d1 - *d0;
          start = Eigen::Isometry3d::Identity();
          start.translation().x() = motion.odometry_m;
        }
      }
      const RegistrationResult joint = registerToFrame(sb, sa, Eigen::Isometry3d::Identity(), start, icp);
      if (!joint.ok && !joint.partial()) {
        ++result.pairs_failed;
        continue;
      }
      last = joint.T_map_cart;
      motion.T_cartI_cartJ = joint.T_map_cart;
      const int index = static_cast<int>(motions.size());
      int seen = 0;
      for (std::size_t k = 0; k < sb.clouds.size(); ++k) {
        const int camera = sb.cameras[k];
        const Eigen::Isometry3d& X = current.at(camera);
        const RegistrationResult r = registerToFrame(alone(sb, k), alone(sa, k), Eigen::Isometry3d::Identity(),
                                                     X.inverse() * joint.T_map_cart * X, icp);
        if (!r.ok && !r.partial()) {
          ++result.camera_motions_failed;
          continue;
        }
        camera_motions.push_back(
            {index, camera, r.T_map_cart, bodyInformation(geometryOnly(r, icp), r.T_map_cart, r.rmse_m)});
        ++seen;
      }
      if (seen > 0) motions.push_back(motion);
      result.camera_motions += seen;
    }
    if (camera_motions.empty())
      throw InputError("no pair of rig frames " + std::to_string(options.gap) +
                       " apart registered: nothing to calibrate the extrinsics from");
    result.ground_planes = static_cast<int>(ground.size());
    result.refinement = refineExtrinsics(nominal, motions, camera_motions, options.refine, ground, correction);
    result.passes = pass + 1;
    // Converged: no camera's correction moved by more than the tolerance this pass.
    double moved_rad = 0, moved_m = 0;
    for (std::size_t c = 0; c < cameras; ++c) {
      const auto& e = result.refinement.cameras[c];
      moved_rad = std::max(moved_rad, (e.correction.head<3>() - correction[c].head<3>()).norm());
      moved_m = std::max(moved_m, (e.correction.tail<3>() - correction[c].tail<3>()).norm());
      correction[c] = e.correction;
      current[c] = e.T_cart_cam;
    }
    result.settled = moved_rad < options.pass_tolerance_deg * M_PI / 180 && moved_m < options.pass_tolerance_mm * 1e-3;
    if (result.settled) break;
  }
  if (progress) progress(1, 1);
  result.wall_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - started).count();
  return result;
}

}  // namespace scanbench
