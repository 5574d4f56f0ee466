#pragma once
/// Procedural road: a lane surface synthesised from an ISO 8608 roughness class, mm-scale
/// macrotexture, lane markings and potholes, with the true wheel-path profiles and their IRI.
#include <Eigen/Core>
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

/// A crack: `longitudinal` (along x from (x, y), `length_m` long), `transverse` (across, centred
/// on (x, y)) or `alligator` (a network of polygonal cells over a `length_m` square centred on
/// (x, y)); a U-shaped groove `width_mm` wide and `depth_mm` deep.
struct CrackSpec {
  std::string type = "longitudinal";
  double x_m = 0.0;
  double y_m = 0.0;
  double length_m = 2.0;
  double width_mm = 5.0;
  double depth_mm = 15.0;
};

/// Loose gravel: stones of `size_mm` range scattered over a disc.
struct GravelSpec {
  double x_m = 0.0;
  double y_m = 0.0;
  double radius_m = 0.3;
  double stones_per_m2 = 6000.0;    ///< about a third of the ground covered at 5-20 mm
  double size_min_mm = 5.0;
  double size_max_mm = 20.0;
};

/// A patch: a rectangle of different surfacing, `height_mm` proud of (or below, < 0) the road.
struct PatchSpec {
  double x_m = 0.0;
  double y_m = 0.0;
  double length_m = 1.0;
  double width_m = 0.8;
  double height_mm = 3.0;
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
  /// Transverse coherence: each component's crest lines are turned from square to the road by
  /// an angle uniform in +-spread, so the wheel paths agree at long wavelengths and not at
  /// short ones; every line along the road keeps the class's PSD. 0: the same profile across.
  double transverse_spread_deg = 45.0;
  std::vector<PotholeSpec> potholes;
  std::vector<CrackSpec> cracks;
  std::vector<GravelSpec> gravel;
  std::vector<PatchSpec> patches;
  bool IsValid(std::string* error) const;
};

/// ISO 8608 displacement PSD Gd(n0) of a class at n0 = 0.1 cycles/m, m^3 (geometric mean of
/// the class limits: A = 16e-6, each further class x4). Throws std::invalid_argument.
double iso8608Gd0(const std::string& iso_class);

/// One wheel-path profile z(x) at spacing dx over [0, length]: sum of cosines with amplitudes
/// sqrt(2 Gd(n) dn) at n = k dn (dn = 0.01 cycles/m) in the band, random phases from `seed`.
std::vector<double> iso8608Profile(const std::string& iso_class, double length_m, double dx_m,
                                   double min_frequency, double max_frequency, std::uint64_t seed);

/// An ISO 8608 surface: z(x, y) = sum_k A_k cos(2 pi (n_k x + m_k y) + phi_k), the profile's
/// components with transverse wavenumbers m_k = n_k tan(theta_k), theta_k uniform in +-spread.
struct RoadSurface {
  std::vector<double> n, m, amplitude, phase;
  /// z at x0 + i dx (i < nx) and each of `ys`: (nx x ys.size()).
  Eigen::MatrixXd evaluate(double x0, double dx, int nx, const std::vector<double>& ys) const;
};
RoadSurface iso8608Surface(const std::string& iso_class, double min_frequency, double max_frequency,
                           double spread_deg, std::uint64_t seed);

/// A surface sampled once on a square grid from (x0, y0) to (x1, y1), looked up bilinearly
/// (clamped at the grid's edges): a road's height without a world, for vehicle studies.
class SampledRoadSurface {
 public:
  SampledRoadSurface(const RoadSurface& surface, double x0, double x1, double y0, double y1, double step_m);
  double operator()(double x, double y) const;

 private:
  double x0_, y0_, step_;
  Eigen::MatrixXd z_;  ///< along x by across y
};

/// Builds the world; throws std::invalid_argument on invalid options.
World buildRoadWorld(const RoadWorldOptions& options);

/// The grid rows with x in [x0, x1] (a tile's last row is its neighbour's first) and the parts
/// centred in [x0, x1); every defect's truth; the wheel-path profiles and IRI only with
/// `profiles` (they span the whole road).
World buildRoadWorldTile(const RoadWorldOptions& options, double x0, double x1, bool profiles);

}  // namespace scanbench
