#pragma once
/// Kinect v2 depth + color at depth resolution: ray-cast geometry, the axial noise model of
/// Fankhauser et al. 2015, the device's working range, and color from material albedo.
#include <Eigen/Geometry>
#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "core/CameraModel.hpp"
#include "core/Frame.hpp"
#include "scenes/World.hpp"
#include "sim/RayCaster.hpp"

namespace scanbench {

struct KinectV2Options {
  PinholeCamera intrinsics;            ///< 512 x 424, fx = fy ~ 365 (70.6 x 60 deg)
  double min_range_m = 0.5;            ///< working range of the device
  double max_range_m = 4.5;
  /// Axial noise, Fankhauser 2015 eq. (the fit for Kinect v2):
  /// sigma_z[mm] = a0 + a1 z + a2 z^2 + a3 z^1.5 theta^2 / (pi/2 - theta)^2, z in m.
  double noise_a0_mm = 1.5;
  double noise_a1_mm = -0.5;
  double noise_a2_mm = 0.3;
  double noise_a3_mm = 0.1;
  bool noise = true;
  double max_incidence_deg = 82.0;     ///< grazing returns beyond this are too weak: invalid
  /// `tof`: each pixel's returns summed as phasors at 16/80/120 MHz and unwrapped (flying
  /// pixels at depth edges, weak returns invalid); noise as phase noise, scaled by the return's
  /// amplitude against a reference target. `gaussian`: the hit's depth plus Fankhauser noise.
  std::string model = "tof";
  /// Pixels at a depth edge (a 4-neighbour more than 1 cm or 2 % away) are sampled by 2 x 2
  /// sub-rays over their footprint; elsewhere one ray stands for the pixel.
  bool edge_subrays = true;
  double reference_nir = 0.5;          ///< reflectivity at which noise is Fankhauser's exactly
  /// Return amplitude (NIR reflectivity x cos(incidence) / range^2 [1/m^2]) below which the
  /// device reports no depth (dark or far surfaces), and above which it saturates.
  double min_amplitude = 0.02;
  double saturation_amplitude = 8.0;
  double specular_gain = 10.0;         ///< mirror lobe: specular x gain x cos(incidence)^exponent
  double specular_exponent = 50.0;
  double max_unwrap_residual_m = 0.05; ///< the three frequencies must agree this well
  /// The driver's edge filter: at a jump in depth of more than `edge_jump_m` across a pixel's
  /// 3 x 3 neighbourhood, drops the pixels lying between their neighbours' depths (flying).
  bool edge_filter = true;
  double edge_jump_m = 0.03;
  /// Time between the captures of the three frequencies (each 3 phase steps) within a frame;
  /// a moving camera sees each frequency from elsewhere. 0: all at the frame's time.
  double subframe_interval_ms = 10.0;
  bool IsValid(std::string* error) const;
};

/// Axial standard deviation (m) at depth z (m) and incidence angle theta (rad).
double kinectAxialSigma(const KinectV2Options& o, double z_m, double theta_rad);

class KinectV2Model {
 public:
  explicit KinectV2Model(KinectV2Options options);
  /// Renders a frame seen from `T_world_cam` (optical frame). Noise is drawn from a counter-based
  /// generator keyed by (noise_seed, frame_key, pixel): the output does not depend on threads.
  Frame render(const RayCaster& caster, const World& world, const Eigen::Isometry3d& T_world_cam,
               double t, int camera, std::uint64_t noise_seed, std::uint64_t frame_key) const;
  /// The same with the camera where it was at each frequency's capture (the raw frames of one
  /// depth frame are taken over `subframe_interval_ms` apiece, see captureTimes): motion during
  /// capture. Color and the Gaussian model use the first.
  Frame render(const RayCaster& caster, const World& world, const std::array<Eigen::Isometry3d, 3>& T_world_cam_at,
               double t, int camera, std::uint64_t noise_seed, std::uint64_t frame_key) const;
  /// Offsets (s) of the three frequencies' captures from the frame's time stamp.
  std::array<double, 3> captureOffsets() const {
    return {0.0, options_.subframe_interval_ms * 1e-3, 2 * options_.subframe_interval_ms * 1e-3};
  }
  const KinectV2Options& options() const { return options_; }

 private:
  /// The ToF depth image from the primary hits (and sub-rays at edges).
  void renderTofDepth(const RayCaster& caster, const World& world, const std::array<Eigen::Isometry3d, 3>& T_world_cam,
                      const std::vector<RayHit>& hits, std::uint64_t frame_seed, cv::Mat& depth_m) const;

  KinectV2Options options_;
  std::vector<Eigen::Vector3f> rays_cam_;  ///< unit pixel rays in the camera frame
  std::vector<Eigen::Vector3f> subrays_cam_;  ///< 4 per pixel, at (+-1/4, +-1/4) of a pixel
};

}  // namespace scanbench
