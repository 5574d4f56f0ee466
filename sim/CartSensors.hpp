#pragma once
/// The cart's own sensors: an IMU (gyroscope and accelerometer, MEMS-like: turn-on bias, bias
/// random walk, white noise) and wheel encoders on the rear axle. Their readings are written as
/// `cart/imu.txt` and `cart/odometry.txt` (columns in the files' headers and the README).
#include <Eigen/Core>
#include <cstdint>
#include <random>
#include <string>

namespace scanbench {

struct ImuOptions {
  double rate_hz = 200.0;
  /// White noise densities and turn-on bias spreads of a consumer MEMS unit (defaults near an
  /// MPU-6000 class part: 0.005 deg/s/sqrt(Hz), 200 ug/sqrt(Hz)).
  double gyro_noise_density = 8.7e-5;     ///< rad/s/sqrt(Hz)
  double gyro_bias_sigma = 1e-3;          ///< rad/s, drawn once per run per axis
  double gyro_bias_walk = 2e-5;           ///< rad/s/sqrt(s)
  double accel_noise_density = 2e-3;      ///< m/s^2/sqrt(Hz)
  double accel_bias_sigma = 0.02;         ///< m/s^2
  double accel_bias_walk = 3e-4;          ///< m/s^2/sqrt(s)
  bool IsValid(std::string* error) const;
};

struct OdometryOptions {
  double rate_hz = 100.0;
  int counts_per_rev = 2048;              ///< encoder counts per wheel revolution
  /// The radius the odometry assumes, relative to the wheels' true one (a worn or mismeasured
  /// wheel): +0.005 reads 0.5 % too far.
  double wheel_radius_error = 0.005;
  bool IsValid(std::string* error) const;
};

/// Measures true body rates and specific force. Deterministic: the noise comes from a
/// generator seeded by `seed`, drawn in sample order.
class ImuModel {
 public:
  ImuModel(const ImuOptions& options, std::uint64_t seed);
  /// One reading from the true angular velocity (rad/s) and specific force (m/s^2), both in the
  /// IMU frame; call once per sample, in time order.
  void measure(const Eigen::Vector3d& gyro_true, const Eigen::Vector3d& accel_true, Eigen::Vector3d* gyro,
               Eigen::Vector3d* accel);
  const Eigen::Vector3d& gyroBias() const { return gyro_bias_; }
  const Eigen::Vector3d& accelBias() const { return accel_bias_; }

 private:
  ImuOptions o_;
  std::mt19937_64 rng_;
  std::normal_distribution<double> normal_{0.0, 1.0};
  Eigen::Vector3d gyro_bias_, accel_bias_;
};

/// Encoder counts of a wheel from its axle angle (rad), and the distance the odometry infers.
inline std::int64_t encoderCounts(double axle_angle_rad, const OdometryOptions& o) {
  return static_cast<std::int64_t>(std::floor(axle_angle_rad / (2 * M_PI) * o.counts_per_rev));
}
inline double odometryDistance(std::int64_t counts, double wheel_radius_m, const OdometryOptions& o) {
  return double(counts) / o.counts_per_rev * 2 * M_PI * wheel_radius_m * (1 + o.wheel_radius_error);
}

}  // namespace scanbench
