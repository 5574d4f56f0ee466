#pragma once
/// `scanbench experiment NAME`: validation studies of the simulator against published figures.
#include <string>
#include <vector>

namespace scanbench {

/// The thesis's flat-plate study (sec. 4.x): a 100 x 100 mm plate of the reference NIR
/// reflectivity, square to the camera at each distance; the standard deviation of the centre
/// pixel over `frames` frames.
struct DepthPrecisionArgs {
  std::string out;
  int frames = 450;
  std::vector<double> distances_m = {0.6, 0.7, 0.8, 0.9, 1.0};
  std::string model = "tof";
  bool keep_frames = false;   ///< each distance's frames as a TUM dataset, DIR/d0.60/...
};

/// Writes DIR/depth_precision.csv (distance_m,std_mm,mean_error_mm,frames) and
/// DIR/depth_precision.png (the measured points, Fankhauser's curve, the thesis's point).
int commandDepthPrecision(const DepthPrecisionArgs& args);


/// Depth error from motion during capture: a plate turned `angle_deg` about the vertical at
/// 1 m, the camera moving sideways at each speed while the three frequencies are captured;
/// DIR/depth_speed.csv (speed_mps,mean_abs_error_mm,rms_error_mm,valid_fraction) against the
/// same frame taken standing still, without noise.
struct DepthSpeedArgs {
  std::string out;
  std::vector<double> speeds_mps = {0.0, 0.1, 0.25, 0.5, 1.0, 1.5, 2.0};
  double angle_deg = 40.0;
};
int commandDepthSpeed(const DepthSpeedArgs& args);

/// Fits the axial-noise coefficients (sensor.noise_a0_mm .. a3_mm) to a unit's measured std:
/// CSV with header `distance_m,std_mm` and optionally `angle_deg` (default 0). a3 (the angle
/// term) is fitted only when angles other than 0 are given; otherwise it keeps its default.
struct CalibrateNoiseArgs {
  std::string measured_csv;
  std::string out;   ///< if set: the keys as a YAML file (else printed only)
};
int commandCalibrateNoise(const CalibrateNoiseArgs& args);

}  // namespace scanbench
