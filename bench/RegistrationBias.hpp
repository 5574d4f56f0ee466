#pragma once
/// The registrations' bias per gap, measured on a reference run (experiment graph-oracle's
/// registration_bias.json) and taken off another run's pose-graph edges
/// (PipelineOptions::registration_bias).
#include <Eigen/Core>
#include <algorithm>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "core/Pipeline.hpp"

namespace scanbench {

/// A registration bias's components in the order of its twist (registration_bias.json).
inline const std::vector<std::string> kRegistrationBiasAxes = {"roll", "pitch", "yaw", "x", "y", "z"};

/// The spread of a set of registration errors (one gap's, each a 6-vector): their mean, sample
/// covariance (n - 1) and the mean's standard error.
struct ErrorStatistics {
  int count = 0;
  Eigen::Matrix<double, 6, 1> mean = Eigen::Matrix<double, 6, 1>::Zero();
  Eigen::Matrix<double, 6, 6> covariance = Eigen::Matrix<double, 6, 6>::Zero();
  Eigen::Matrix<double, 6, 1> std() const { return covariance.diagonal().cwiseSqrt(); }
  Eigen::Matrix<double, 6, 1> sem() const { return (covariance.diagonal() / std::max(1, count)).cwiseSqrt(); }
};
ErrorStatistics errorStatistics(const std::vector<Eigen::Matrix<double, 6, 1>>& errors);

/// What a registration's bias depends on among the pipeline's options: registration_bias.json
/// records them, and a run applies the file only with the same.
nlohmann::json registrationBiasConditions(const PipelineOptions& o);

/// registration_bias.json files into `o.registration_bias`, each checked against the options it
/// was measured with (`o`'s, so set them first); several are pooled, each gap's bias weighted by
/// its edges. `axes` (of kRegistrationBiasAxes) are taken off, the others left. Throws
/// InputError naming the file.
void readRegistrationBias(const std::vector<std::string>& paths, const std::vector<std::string>& axes,
                          PipelineOptions& o);

}  // namespace scanbench
