#include "sim/CartSensors.hpp"

#include <cmath>

namespace scanbench {

bool ImuOptions::IsValid(std::string* error) const {
  if (!(rate_hz >= 10 && rate_hz <= 2000) || gyro_noise_density < 0 || gyro_bias_sigma < 0 || gyro_bias_walk < 0 ||
      accel_noise_density < 0 || accel_bias_sigma < 0 || accel_bias_walk < 0) {
    if (error) *error = "imu: rate_hz in [10, 2000], noise and bias figures >= 0";
    return false;
  }
  return true;
}

bool OdometryOptions::IsValid(std::string* error) const {
  if (!(rate_hz >= 1 && rate_hz <= 2000) || counts_per_rev < 1 || !(std::abs(wheel_radius_error) < 0.2)) {
    if (error) *error = "odometry: rate_hz in [1, 2000], counts_per_rev >= 1, |wheel_radius_error| < 0.2";
    return false;
  }
  return true;
}

ImuModel::ImuModel(const ImuOptions& options, std::uint64_t seed) : o_(options), rng_(seed ^ 0x696d7500ULL) {
  for (int k = 0; k < 3; ++k) gyro_bias_[k] = o_.gyro_bias_sigma * normal_(rng_);
  for (int k = 0; k < 3; ++k) accel_bias_[k] = o_.accel_bias_sigma * normal_(rng_);
}

void ImuModel::measure(const Eigen::Vector3d& gyro_true, const Eigen::Vector3d& accel_true, Eigen::Vector3d* gyro,
                       Eigen::Vector3d* accel) {
  const double dt = 1.0 / o_.rate_hz;
  // Discrete white noise of a density: sigma = density x sqrt(rate). Bias walks by
  // walk x sqrt(dt) a sample.
  const double gyro_sigma = o_.gyro_noise_density * std::sqrt(o_.rate_hz);
  const double accel_sigma = o_.accel_noise_density * std::sqrt(o_.rate_hz);
  for (int k = 0; k < 3; ++k) {
    (*gyro)[k] = gyro_true[k] + gyro_bias_[k] + gyro_sigma * normal_(rng_);
    (*accel)[k] = accel_true[k] + accel_bias_[k] + accel_sigma * normal_(rng_);
  }
  for (int k = 0; k < 3; ++k) {
    gyro_bias_[k] += o_.gyro_bias_walk * std::sqrt(dt) * normal_(rng_);
    accel_bias_[k] += o_.accel_bias_walk * std::sqrt(dt) * normal_(rng_);
  }
}

}  // namespace scanbench
