#pragma once
/// Procedural road: a lane surface synthesised from an ISO 8608 roughness class, mm-scale
/// macrotexture, lane markings and potholes, with the true wheel-path profiles and their IRI.
#include <cstdint>
#include <string>
#include <vector>

#include "scenes/World.hpp"

namespace scanbench {

struct PotholeSpec {
  double x_m = 0.0;
  double y_m = 0.0;
  double diameter_m = 0.4;
  double depth_mm = 50.0;
};

struct RoadWorldOptions {
  std::uint64_t seed = 1;
  double length_m = 100.0;
  double width_m = 3.5;                ///< one lane, centred on y = 0
  std::string iso_class = "B";         ///< ISO 8608 class A..H
  double min_frequency = 0.01;         ///< cycles/m, band of the synthesis ...
  double max_frequency = 10.0;         ///< ... (ISO 8608)
  double wheel_track_m = 1.8;          ///< distance between the wheel paths
  double grid_dx_m = 0.01;             ///< mesh spacing along the road
  double grid_dy_m = 0.02;             ///< and across
  double macrotexture_mm = 0.8;        ///< amplitude of the mm-scale texture (coarse concrete)
  bool markings = true;                ///< white edge lines
  std::vector<PotholeSpec> potholes;
  bool IsValid(std::string* error) const;
};

/// ISO 8608 displacement PSD Gd(n0) of a class at n0 = 0.1 cycles/m, m^3 (geometric mean of
/// the class limits: A = 16e-6, each further class x4). Throws std::invalid_argument.
double iso8608Gd0(const std::string& iso_class);

/// One wheel-path profile z(x) at spacing dx over [0, length]: sum of cosines with amplitudes
/// sqrt(2 Gd(n) dn) at n = k dn (dn = 0.01 cycles/m) in the band, random phases from `seed`.
std::vector<double> iso8608Profile(const std::string& iso_class, double length_m, double dx_m,
                                   double min_frequency, double max_frequency, std::uint64_t seed);

/// Builds the world; throws std::invalid_argument on invalid options.
World buildRoadWorld(const RoadWorldOptions& options);

}  // namespace scanbench
