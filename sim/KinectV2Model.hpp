#pragma once
/// Kinect v2 depth and color cameras: ray-cast geometry through the factory lens models, the
/// time-of-flight depth measurement (see KinectV2Options::model), and the color camera with its
/// own pose, exposure (motion blur) and time stamp.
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

/// Factory color intrinsics of a Kinect v2 (libfreenect2's ColorCameraParams defaults):
/// 1920 x 1080, 84.1 x 53.8 deg.
PinholeCamera kinectV2ColorIntrinsics();

/// The color camera of the unit.
struct KinectColorOptions {
  bool enabled = true;
  PinholeCamera intrinsics = kinectV2ColorIntrinsics();
  /// Color optical centre in the depth optical frame (the lenses sit 5.2 cm apart), axes parallel.
  Eigen::Vector3d offset_m{0.052, 0.0, 0.0};
  /// Exposure time: the image integrates the scene over it (motion blur).
  double exposure_ms = 15.0;
  /// Color is not synchronised with depth: the middle of its exposure, and its time stamp, lie
  /// this long after the depth frame's.
  double delay_ms = 8.0;
  double noise_dn = 1.5;               ///< image noise, standard deviation in 8-bit levels
  Eigen::Isometry3d T_depth_color() const {
    Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
    T.translation() = offset_m;
    return T;
  }
  bool IsValid(std::string* error) const;
};

struct KinectV2Options {
  PinholeCamera intrinsics;            ///< 512 x 424, fx = fy ~ 365 (70.6 x 60 deg), distorted
  KinectColorOptions color;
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
  /// What a depth frame's time stamp (and so its ground truth) says: `first_capture`, its
  /// 80 MHz capture's instant; `depth`, the instant its depth shows (the decode's f^2-weighted
  /// mean of the captures, 13.8 ms later at the default interval; see
  /// depthTimeAfterFirstCapture). The color camera's exposure follows the first capture either way.
  std::string depth_stamp = "first_capture";
  /// Motion within a frame that moves every surface point by less than this is rendered by
  /// meeting each pixel's moved ray exactly with the triangle the first capture saw where it
  /// lands, cast again where that cannot be trusted (no hit, a triangle seen elsewhere, a
  /// depth edge the baseline may bring in front); edge pixels' sub-rays are always cast. More,
  /// and each capture is cast anew: parallax at depth edges grows with the baseline.
  double motion_replane_m = 0.003;

  // Optional effects, all off by default (the noise above is calibrated on the device's output,
  // which already holds whatever its driver filters).
  /// The driver's bilateral filter on depth: 3 x 3, spatial sigma 1 pixel, range sigma below.
  bool bilateral_filter = false;
  double bilateral_sigma_m = 0.005;
  /// Single-bounce multipath: light from the emitter reaching a pixel's surface by way of
  /// another surface (concave corners: rail web and tie plate, spike and plate). Estimated by
  /// `multipath_samples` cosine-distributed secondary rays per pixel; each adds its path's
  /// phasor to the pixel's sum.
  bool multipath = false;
  int multipath_samples = 2;
  /// Ambient near infrared (sunlight) as a return amplitude per unit reflectivity (the units of
  /// the return amplitude, 1/m^2): adds shot noise (phase noise x sqrt(1 + ambient / return))
  /// and counts towards saturation. 0: the enclosure keeps it dark.
  double ambient_nir = 0.0;
  /// Systematic range errors: a constant offset, the periodic "wiggling" error of the
  /// modulation's harmonics (amplitude, period in range), and a temperature drift that decays
  /// as the unit warms up (offset when cold, time constant, time since power-on at t = 0).
  double range_offset_mm = 0.0;
  double wiggling_amplitude_mm = 0.0;
  double wiggling_period_m = 0.468;    ///< a quarter of the 80 MHz wrap, c / (8 x 80 MHz)
  double temperature_drift_mm = 0.0;
  double warmup_tau_s = 600.0;
  double powered_on_s = 0.0;
  /// Interference between units: another unit's emitter lights the surfaces too (if it sees
  /// them): its light adds shot noise like ambient light, and, as the units' clocks are not
  /// locked, a phasor at a random phase per frame and frequency, reduced by
  /// `interference_coherence` (how little the beat between the units' modulation averages out
  /// over an exposure).
  bool interference = false;
  double interference_coherence = 0.1;
  /// Decode the pixels with one return in each capture four at a time, run the edge filter on
  /// eight at a time and encode the color image eight pixels at a time, with AVX2 where the CPU
  /// has it: the same bits as the scalar passes (false: the scalar passes alone; for tests and
  /// benchmarks, not a scenario key).
  bool simd = true;
  bool IsValid(std::string* error) const;
};

/// Axial standard deviation (m) at depth z (m) and incidence angle theta (rad).
double kinectAxialSigma(const KinectV2Options& o, double z_m, double theta_rad);

class KinectV2Model {
 public:
  explicit KinectV2Model(KinectV2Options options);
  /// Renders a depth frame seen from `T_world_cam` (depth optical frame), with its ground-truth
  /// channels (Frame::depth_true_m, amplitude, material). Noise is drawn from a counter-based
  /// generator keyed by (noise_seed, frame_key, pixel): the output does not depend on threads.
  Frame render(const RayCaster& caster, const World& world, const Eigen::Isometry3d& T_world_cam,
               double t, int camera, std::uint64_t noise_seed, std::uint64_t frame_key) const;
  /// The same with the camera where it was at each frequency's capture (the raw frames of one
  /// depth frame are taken over `subframe_interval_ms` apiece, see captureTimes): motion during
  /// capture. The Gaussian model uses the first.
  /// `other_emitters`: where the other units' emitters are (world), for `interference`.
  Frame render(const RayCaster& caster, const World& world, const std::array<Eigen::Isometry3d, 3>& T_world_cam_at,
               double t, int camera, std::uint64_t noise_seed, std::uint64_t frame_key,
               const std::vector<Eigen::Vector3d>& other_emitters = {}) const;
  /// Offsets (s) of the three frequencies' captures (80, 16, 120 MHz, as kKinectFrequencies)
  /// from the first.
  std::array<double, 3> captureOffsets() const {
    return {0.0, options_.subframe_interval_ms * 1e-3, 2 * options_.subframe_interval_ms * 1e-3};
  }
  /// The camera at each capture when it moves at `velocity` (m/s, its own frame) from
  /// `T_world_cam` at the first: render()'s poses for motion during capture.
  std::array<Eigen::Isometry3d, 3> capturePoses(const Eigen::Isometry3d& T_world_cam,
                                                const Eigen::Vector3d& velocity) const {
    std::array<Eigen::Isometry3d, 3> at;
    const auto offsets = captureOffsets();
    for (int k = 0; k < 3; ++k) at[k] = T_world_cam * Eigen::Translation3d(velocity * offsets[k]);
    return at;
  }
  /// The instant a depth frame's depth shows, after its first capture (s). The decode's range is the captures' f^2-weighted mean, to first order the range from where
  /// the camera was at their f^2-weighted mean time (13.8 ms at the default interval). The
  /// Gaussian model's depth is its first capture's.
  double depthTimeAfterFirstCapture() const { return depthTimeAfterFirstCapture(options_); }
  static double depthTimeAfterFirstCapture(const KinectV2Options& options);
  /// The frame's time stamp after its first capture (s): KinectV2Options::depth_stamp's.
  double stampAfterFirstCapture() const { return stampAfterFirstCapture(options_); }
  static double stampAfterFirstCapture(const KinectV2Options& options) {
    return options.depth_stamp == "depth" ? depthTimeAfterFirstCapture(options) : 0.0;
  }
  /// The color image of the depth camera moving from `T_world_depth_open` to
  /// `T_world_depth_close` while the shutter is open: rendered sharp at mid-exposure, then
  /// blurred along each pixel's own image motion over the exposure, then image noise.
  cv::Mat renderColor(const RayCaster& caster, const World& world, const Eigen::Isometry3d& T_world_depth_open,
                      const Eigen::Isometry3d& T_world_depth_close, std::uint64_t noise_seed,
                      std::uint64_t frame_key) const;
  /// Offsets (s) of the color exposure's opening and closing from the depth frame's time stamp.
  std::array<double, 2> colorExposure() const {
    const auto& c = options_.color;
    return {(c.delay_ms - c.exposure_ms / 2) * 1e-3, (c.delay_ms + c.exposure_ms / 2) * 1e-3};
  }
  const KinectV2Options& options() const { return options_; }

 private:
  /// The ToF depth image from the primary hits along `dirs` (world; and sub-rays at edges).
  void renderTofDepth(const RayCaster& caster, const World& world, const std::array<Eigen::Isometry3d, 3>& T_world_cam,
                      const std::vector<Eigen::Vector3f>& dirs, const std::vector<RayHit>& hits,
                      std::uint64_t frame_seed, double t,
                      const std::vector<Eigen::Vector3d>& other_emitters, cv::Mat& depth_m) const;

  KinectV2Options options_;
  std::vector<Eigen::Vector3f> rays_cam_;  ///< unit pixel rays in the camera frame
  std::vector<Eigen::Vector3f> subrays_cam_;  ///< 4 per pixel, at (+-1/4, +-1/4) of a pixel
  std::vector<Eigen::Vector3f> color_rays_cam_;  ///< unit color pixel rays, color optical frame
};

}  // namespace scanbench
