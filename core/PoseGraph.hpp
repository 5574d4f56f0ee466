#pragma once
/// A pose graph over the rig's cart poses, solved with Ceres: relative edges (pairwise
/// registrations, each weighted by its information), absolute edges (localisation in a prior
/// map), and a robust loss so that one bad edge cannot bend the whole trajectory.
#include <Eigen/Core>
#include <Eigen/Geometry>
#include <iosfwd>
#include <string>
#include <utility>
#include <vector>

namespace scanbench {

using Information6 = Eigen::Matrix<double, 6, 6>;

/// Information of a registration whose Gauss-Newton matrix `H` (left perturbation
/// (omega, v) about the pose's own position, map axes; residuals in metres) was found at
/// `T_map_cart` with residual RMSE `rmse_m`: the information of the right (body-frame)
/// perturbation that the pose graph's edges use. `rmse_floor_m` keeps perfect fits finite;
/// `correlation` divides it because neighbouring pixels' residuals are not independent.
Information6 bodyInformation(const Information6& H, const Eigen::Isometry3d& T_map_cart,
                             double rmse_m, double rmse_floor_m = 5e-4, double correlation = 16.0);

/// Upper-triangular square root S of an information matrix (S^T S = info), regularised so that
/// a direction the measurement does not see gets no weight rather than a failed factorisation.
Information6 sqrtInformation(const Information6& info);

struct PoseGraphOptions {
  double huber = 3.0;        ///< robust loss scale, in standard deviations of an edge's residual
  int max_iterations = 50;
  /// Gravity edges (addGravity): its magnitude, and the std of the prior that keeps the
  /// accelerometer's tilt (its bias and misalignment, as a direction) near zero: the tilt and
  /// a tilt of the map's 'up' trade off exactly where the heading never changes, and the poses
  /// come out the same either way.
  double gravity_mps2 = 9.80665;
  double accel_tilt_sigma_rad = 0.005;
  /// Gyro edges (addGyro): the gyroscope's bias random walk, rad/s/sqrt(s), which ties each
  /// interval's bias to the next one's.
  double gyro_bias_walk = 2e-5;
  /// Gravity edges: the accelerometer's bias random walk along the cart's x, m/s^2/sqrt(s), the
  /// part that trades with pitch. 0: its tilt is one constant for the whole run; above 0 the
  /// tilt about the cart's y (its x component) walks from edge to edge by this (over g, as a
  /// direction), from the first edge's. Across the cart the tilt stays one constant: on the
  /// 100 m rail survey its walk as well cost a millimetre across the track (docs/vehicles.md).
  double accel_bias_walk = 0.0;
  /// Above 0: each group of relative edges (RelativeEdge::bias_group; the pipeline groups its
  /// registrations by how many frames they span) reads the pitch off by a constant of its own,
  /// solved for with this std as its prior; gravity edges make it observable.
  double edge_pitch_bias_sigma_rad = 0.0;
  bool IsValid(std::string* error) const;
};

struct PoseGraphSummary {
  int poses = 0;
  int relative_edges = 0;
  int absolute_edges = 0;
  int gravity_edges = 0;
  int gyro_edges = 0;
  /// Gyro edges: the bias correction solved for at the first and the last interval (rad/s,
  /// cart axes; added to the bias the rotations were integrated with).
  Eigen::Vector3d gyro_bias_first = Eigen::Vector3d::Zero(), gyro_bias_last = Eigen::Vector3d::Zero();
  Eigen::Vector3d accel_tilt = Eigen::Vector3d::Zero();  ///< rad, cart axes (gravity edges)
  /// Each bias group's pitch bias (rad), by group, where solved for.
  std::vector<std::pair<int, double>> edge_pitch_bias;
  Eigen::Vector3d up_in_map = Eigen::Vector3d::UnitZ();  ///< the map's 'up' (gravity edges)
  double initial_cost = 0.0;
  double final_cost = 0.0;
  int iterations = 0;
  bool converged = false;
  double solve_ms = 0.0;
};

/// What a relative edge comes from (its measurement may be edited by experiments that know the
/// truth, which need to tell the registrations apart from the wheels).
enum class RelativeSource { registration, odometry, motion_prior };

/// A relative edge: T_j_i measures T_j^-1 * T_i, with information on the body-frame
/// perturbation (omega, v) of pose i.
struct RelativeEdge {
  int i, j;
  Eigen::Isometry3d T_j_i;
  Information6 information;
  RelativeSource source;
  /// Edges of one group share a pitch bias, solved for where PoseGraphOptions::
  /// edge_pitch_bias_sigma_rad > 0 (-1: none).
  int bias_group = -1;
};

class PoseGraph {
 public:
  /// Adds a pose with its initial value; returns its index.
  int addPose(const Eigen::Isometry3d& T_map_cart);
  /// Measurement of T_j^-1 * T_i (pose i seen from pose j) with information on the body-frame
  /// perturbation (omega, v) of pose i.
  void addRelative(int i, int j, const Eigen::Isometry3d& T_j_i, const Information6& information,
                   RelativeSource source = RelativeSource::registration, int bias_group = -1);
  /// Measurement of pose i itself in the map frame.
  void addAbsolute(int i, const Eigen::Isometry3d& T_map_cart, const Information6& information);
  /// The accelerometer about pose i (at time t), which lies between poses `prev` and `next`
  /// (at t_prev < t < t_next; h1 = t - t_prev, h2 = t_next - t): `f_cart` is its specific force
  /// averaged with the hat weight of ImuLog::specificForceAbout, with std `sigma` per axis, in
  /// pose i's cart axes. Its direction measures that of R_i^T (a + g up), plus a small tilt c
  /// (the accelerometer's bias and misalignment; one constant, or walking from edge to edge with
  /// PoseGraphOptions::accel_bias_walk: add the edges in time order): a = 2 (v2 - v1) / (h1 + h2) is the same
  /// weighted mean of the acceleration, exactly, from the mean velocities v1, v2 the positions
  /// give over the two intervals; up is the map's 'up'; up and c are solved for. Only the
  /// direction: a MEMS bias walks (about 1 mg over the 1000 s of the 100 m rail survey), and
  /// with the magnitude the solver traded a tilted 'up' against pitch to follow it. This holds
  /// roll and pitch to gravity, which no chain of registrations can (their small biases add
  /// up). The IMU's lever arm from the cart's origin is left out: at a cart's rates its
  /// centripetal and tangential terms are far below the noise.
  void addGravity(int prev, int i, int next, double t_prev, double t, double t_next, const Eigen::Vector3d& f_cart,
                  const Eigen::Vector3d& sigma);
  /// The gyroscope between poses `prev` and `i` (at t_prev < t): `R_measured` its rates less a
  /// bias b0 integrated over the interval (ImuLog::rotationBetween), `sigma_rad` the std of that
  /// integral's angle per axis (the white noise: density x sqrt(t - t_prev)). It measures
  /// R_prev^T R_i, with the rest of the bias, db, solved for: each interval has its own, tied to
  /// the interval added before it by the bias walk (PoseGraphOptions::gyro_bias_walk), so add
  /// the intervals in time order. Residual: Log(R_measured^T R_prev^T R_i) + db (t - t_prev),
  /// to first order in db. A registration's heading is its least certain rotation (the rails
  /// run along the view; 0.1 mrad a pair on the 100 m rail survey), and unlike the skip edges'
  /// the gyro's error does not grow with the distance between the frames.
  void addGyro(int prev, int i, double t_prev, double t, const Eigen::Matrix3d& R_measured, double sigma_rad);
  /// Fixes pose i (the first pose when nothing else anchors the map frame).
  void fix(int i);

  PoseGraphSummary optimize(const PoseGraphOptions& options);

  int size() const { return static_cast<int>(poses_.size()); }
  /// The relative edges in the order they were added.
  const std::vector<RelativeEdge>& relativeEdges() const { return relative_; }
  /// Replaces edge k's measurement (its information and source stay).
  void setRelativeMeasurement(std::size_t k, const Eigen::Isometry3d& T_j_i) { relative_.at(k).T_j_i = T_j_i; }
  Eigen::Isometry3d pose(int i) const;

  /// The graph in g2o's text format, so that g2o, GTSAM or a script can read the problem this
  /// graph solves: a VERTEX_SE3:QUAT per pose at its current value (before optimize(): the
  /// chained start), FIX for the fixed ones, and an EDGE_SE3:QUAT per relative edge. g2o's edge
  /// "a b" measures T_a^-1 T_b with its information on (translation, quaternion vector part) of
  /// that error, upper triangle by rows; addRelative's (i, j, T_j_i) is written as "j i" and
  /// its (omega, v) information mapped over exactly (omega = 2 q_vec). Absolute and gravity
  /// edges have no g2o type of this form, nor gyro edges (they carry a bias state): their counts
  /// are in the header's comments.
  void writeG2o(std::ostream& out) const;

 private:
  struct Absolute {
    int i;
    Eigen::Isometry3d T;
    Information6 information;
  };
  // Per pose: quaternion (x, y, z, w as Eigen stores it) and translation.
  std::vector<Eigen::Matrix<double, 7, 1>> poses_;
  std::vector<RelativeEdge> relative_;
  std::vector<Absolute> absolute_;
  struct Gravity {
    int prev, i, next;
    double t, h1, h2;
    Eigen::Vector3d f, sigma;
  };
  std::vector<Gravity> gravity_;
  struct Gyro {
    int prev, i;
    double t_prev, t;
    Eigen::Quaterniond q;
    double sigma;
  };
  std::vector<Gyro> gyro_;
  std::vector<int> fixed_;
};

}  // namespace scanbench
