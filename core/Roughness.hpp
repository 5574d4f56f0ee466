#pragma once
/// Road roughness: the International Roughness Index by the golden quarter car (Sayers 1995,
/// "On the calculation of International Roughness Index from longitudinal road profile").
#include <Eigen/Core>
#include <string>
#include <vector>

namespace scanbench {

struct IriOptions {
  double speed_mps = 80.0 / 3.6;   ///< simulated speed: 80 km/h
  double smoothing_m = 0.25;       ///< moving-average base length (tyre envelope)
  double initial_m = 11.0;         ///< the initial state from the mean slope of the first 11 m
  bool IsValid(std::string* error) const;
};

/// Discretisation of the golden car for a profile step dx: state transition S and input P for
/// the slope-form states (sprung and unsprung displacement rates over V and their derivatives).
struct GoldenCar {
  Eigen::Matrix4d S;
  Eigen::Vector4d P;
};
GoldenCar goldenCar(double dx_m, double speed_mps = 80.0 / 3.6);

/// IRI in m/km of a profile sampled every `dx_m` metres (elevations in metres). Throws
/// std::invalid_argument if the profile is shorter than the smoothing base plus one step.
double internationalRoughnessIndex(const std::vector<double>& elevation_m, double dx_m,
                                   const IriOptions& options = {});

}  // namespace scanbench
