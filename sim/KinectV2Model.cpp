#include "sim/KinectV2Model.hpp"

#include "sim/TimeOfFlight.hpp"

#include <tbb/parallel_for.h>

#include <cmath>
#include <complex>
#include <stdexcept>

namespace scanbench {

namespace {

std::uint64_t splitmix64(std::uint64_t x) {
  x += 0x9e3779b97f4a7c15ULL;
  x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ULL;
  x = (x ^ (x >> 27)) * 0x94d049bb133111ebULL;
  return x ^ (x >> 31);
}

double uniform01(std::uint64_t h) { return ((h >> 11) + 0.5) * (1.0 / 9007199254740992.0); }

/// Standard normal from a 64-bit key (Box-Muller on two derived uniforms).
double gaussian(std::uint64_t key) {
  const double u1 = uniform01(splitmix64(key)), u2 = uniform01(splitmix64(key ^ 0x5bd1e995ULL));
  return std::sqrt(-2.0 * std::log(u1)) * std::cos(2.0 * M_PI * u2);
}

/// Smooth value noise in [-1, 1] on a lattice of `cell` metres (trilinear).
double valueNoise(const Eigen::Vector3d& p, double cell, std::uint64_t seed) {
  const Eigen::Vector3d q = p / cell;
  const Eigen::Vector3d f = q.array().floor();
  const Eigen::Vector3d w = q - f;
  const auto lattice = [&](int dx, int dy, int dz) {
    const std::uint64_t k = seed ^ (std::uint64_t(std::int64_t(f.x()) + dx) * 0x9E3779B1ULL) ^
                            (std::uint64_t(std::int64_t(f.y()) + dy) * 0x85EBCA77ULL << 1) ^
                            (std::uint64_t(std::int64_t(f.z()) + dz) * 0xC2B2AE3DULL << 2);
    return 2.0 * uniform01(splitmix64(k)) - 1.0;
  };
  double v = 0;
  for (int c = 0; c < 8; ++c) {
    const int dx = c & 1, dy = (c >> 1) & 1, dz = (c >> 2) & 1;
    v += lattice(dx, dy, dz) * (dx ? w.x() : 1 - w.x()) * (dy ? w.y() : 1 - w.y()) *
         (dz ? w.z() : 1 - w.z());
  }
  return v;
}

}  // namespace

bool KinectV2Options::IsValid(std::string* error) const {
  if (!intrinsics.IsValid(error)) return false;
  if (!(min_range_m > 0 && max_range_m > min_range_m)) {
    if (error) *error = "range must satisfy 0 < min_range_m < max_range_m";
    return false;
  }
  if (!(max_incidence_deg > 0 && max_incidence_deg < 90)) {
    if (error) *error = "max_incidence_deg must be in (0, 90)";
    return false;
  }
  if (model != "tof" && model != "gaussian") {
    if (error) *error = "model must be tof or gaussian";
    return false;
  }
  if (!(reference_nir > 0 && min_amplitude >= 0 && saturation_amplitude > min_amplitude &&
        specular_gain >= 0 && specular_exponent >= 1 && max_unwrap_residual_m > 0)) {
    if (error) *error = "ToF parameters: reference_nir > 0, 0 <= min_amplitude < saturation_amplitude, "
                        "specular_gain >= 0, specular_exponent >= 1, max_unwrap_residual_m > 0";
    return false;
  }
  return true;
}

double kinectAxialSigma(const KinectV2Options& o, double z, double theta) {
  const double g = theta * theta / std::pow(M_PI / 2 - theta, 2);
  const double mm = o.noise_a0_mm + o.noise_a1_mm * z + o.noise_a2_mm * z * z +
                    o.noise_a3_mm * std::pow(z, 1.5) * g;
  return std::max(0.0, mm) * 1e-3;
}

KinectV2Model::KinectV2Model(KinectV2Options options) : options_(std::move(options)) {
  std::string error;
  if (!options_.IsValid(&error)) throw std::invalid_argument("sensor: " + error);
  const auto& K = options_.intrinsics;
  rays_cam_.resize(static_cast<std::size_t>(K.width) * K.height);
  subrays_cam_.resize(rays_cam_.size() * 4);
  for (int v = 0; v < K.height; ++v)
    for (int u = 0; u < K.width; ++u) {
      rays_cam_[v * K.width + u] = K.unproject(u, v, 1.0).normalized().cast<float>();
      for (int k = 0; k < 4; ++k)
        subrays_cam_[(v * K.width + u) * 4 + k] =
            K.unproject(u + ((k & 1) ? 0.25 : -0.25), v + ((k & 2) ? 0.25 : -0.25), 1.0).normalized().cast<float>();
    }
}

Frame KinectV2Model::render(const RayCaster& caster, const World& world,
                            const Eigen::Isometry3d& T_world_cam, double t, int camera,
                            std::uint64_t noise_seed, std::uint64_t frame_key) const {
  const auto& K = options_.intrinsics;
  const Eigen::Matrix3f R = T_world_cam.linear().cast<float>();
  std::vector<Eigen::Vector3f> dirs(rays_cam_.size());
  for (std::size_t i = 0; i < dirs.size(); ++i) dirs[i] = R * rays_cam_[i];
  const Eigen::Vector3f origin = T_world_cam.translation().cast<float>();
  std::vector<RayHit> hits;
  // Rays reach a little past the far limit so that the range check below decides.
  caster.castImage(origin, dirs, K.width, K.height, float(options_.max_range_m * 1.5), hits);

  Frame frame;
  frame.t = t;
  frame.camera = camera;
  frame.depth_m = cv::Mat(K.height, K.width, CV_32FC1, cv::Scalar(0));
  frame.bgr = cv::Mat(K.height, K.width, CV_8UC3, cv::Scalar(0, 0, 0));
  const double cos_max = std::cos(options_.max_incidence_deg * M_PI / 180);
  const std::uint64_t frame_seed = splitmix64(noise_seed ^ splitmix64(frame_key));
  tbb::parallel_for(0, K.height, [&](int v) {
    float* depth = frame.depth_m.ptr<float>(v);
    cv::Vec3b* bgr = frame.bgr.ptr<cv::Vec3b>(v);
    for (int u = 0; u < K.width; ++u) {
      const int i = v * K.width + u;
      const RayHit& h = hits[i];
      if (h.range <= 0) continue;
      const Eigen::Vector3f& d_cam = rays_cam_[i];
      const double z = h.range * d_cam.z();
      const double cos_inc = std::abs(double(h.normal.dot(dirs[i])));
      const Eigen::Vector3d p_world = origin.cast<double>() + double(h.range) * dirs[i].cast<double>();
      const std::uint16_t material_id = h.material;
      const Material& m = world.materials[material_id];
      // Color: albedo with mm-scale texture, lit by the enclosure's LEDs beside the camera.
      const double texture =
          1.0 + m.texture_contrast * (0.6 * valueNoise(p_world, 0.004, 17 + 7919ULL * material_id) +
                                      0.4 * valueNoise(p_world, 0.015, 101));
      const double shade = (0.3 + 0.7 * cos_inc) * texture;
      for (int c = 0; c < 3; ++c) bgr[u][c] = gammaEncode8(m.albedo_rgb[2 - c] * shade);
      if (z < options_.min_range_m || z > options_.max_range_m || cos_inc < cos_max) continue;
      if (options_.model == "tof") continue;  // decoded below from the pixel's phasors
      double z_meas = z;
      if (options_.noise) {
        const double theta = std::acos(std::min(1.0, cos_inc));
        z_meas += kinectAxialSigma(options_, z, theta) * gaussian(frame_seed ^ std::uint64_t(i) * 0x2545F4914F6CDD1DULL);
      }
      depth[u] = static_cast<float>(z_meas);
    }
  });
  if (options_.model == "tof") renderTofDepth(caster, world, T_world_cam, hits, frame_seed, frame.depth_m);
  return frame;
}

namespace {

/// Amplitude of one return: Lambertian NIR reflectance plus the mirror lobe towards the camera
/// (the emitter sits beside the lens), falling with the square of the range.
double returnAmplitude(const KinectV2Options& o, const Material& m, double range_m, double cos_inc) {
  const double specular = m.specular * o.specular_gain * std::pow(cos_inc, o.specular_exponent);
  return (m.nir_reflectivity * cos_inc + specular) / (range_m * range_m);
}

}  // namespace

void KinectV2Model::renderTofDepth(const RayCaster& caster, const World& world,
                                   const Eigen::Isometry3d& T_world_cam, const std::vector<RayHit>& hits,
                                   std::uint64_t frame_seed, cv::Mat& depth_m) const {
  const auto& K = options_.intrinsics;
  const int W = K.width, H = K.height;
  const Eigen::Matrix3f R = T_world_cam.linear().cast<float>();
  const Eigen::Vector3f origin = T_world_cam.translation().cast<float>();
  // Pixels at a depth edge get sub-rays over their footprint.
  std::vector<int> edge_pixels;
  if (options_.edge_subrays) {
    for (int v = 0; v < H; ++v)
      for (int u = 0; u < W; ++u) {
        const float r = hits[v * W + u].range;
        bool edge = false;
        for (const auto& [du, dv] : {std::pair{1, 0}, std::pair{-1, 0}, std::pair{0, 1}, std::pair{0, -1}}) {
          const int uu = u + du, vv = v + dv;
          if (uu < 0 || vv < 0 || uu >= W || vv >= H) continue;
          const float q = hits[vv * W + uu].range;
          edge |= (r > 0) != (q > 0) || std::abs(r - q) > std::max(0.01f, 0.02f * r);
        }
        if (edge) edge_pixels.push_back(v * W + u);
      }
  }
  std::vector<Eigen::Vector3f> sub_dirs(edge_pixels.size() * 4);
  for (std::size_t e = 0; e < edge_pixels.size(); ++e)
    for (int k = 0; k < 4; ++k) sub_dirs[e * 4 + k] = R * subrays_cam_[edge_pixels[e] * 4 + k];
  std::vector<RayHit> sub_hits;
  caster.castRays(origin, sub_dirs, float(options_.max_range_m * 1.5), sub_hits);
  std::vector<int> edge_index(static_cast<std::size_t>(W) * H, -1);
  for (std::size_t e = 0; e < edge_pixels.size(); ++e) edge_index[edge_pixels[e]] = static_cast<int>(e);

  double f2 = 0;
  for (double f : kKinectFrequencies) f2 += f * f;
  const double cos_max = std::cos(options_.max_incidence_deg * M_PI / 180);
  cv::Mat decoded(H, W, CV_32FC1, cv::Scalar(0));
  tbb::parallel_for(0, H, [&](int v) {
    float* out = decoded.ptr<float>(v);
    for (int u = 0; u < W; ++u) {
      const int i = v * W + u;
      const RayHit& centre = hits[i];
      if (centre.range <= 0) continue;
      const Eigen::Vector3f dir = R * rays_cam_[i];
      const double cos_centre = std::abs(double(centre.normal.dot(dir)));
      // The pixel's returns, summed as phasors.
      std::array<std::complex<double>, 3> S{};
      double amplitude_sum = 0;
      auto add = [&](const RayHit& h, const Eigen::Vector3f& d, double share) {
        if (h.range <= 0) return;
        const double cos_inc = std::abs(double(h.normal.dot(d)));
        const double a = share * returnAmplitude(options_, world.materials[h.material], h.range, cos_inc);
        const auto p = tofPhasors(h.range, a);
        for (int k = 0; k < 3; ++k) S[k] += p[k];
        amplitude_sum += a;
      };
      const int e = edge_index[i];
      if (e < 0) add(centre, dir, 1.0);
      else
        for (int k = 0; k < 4; ++k) add(sub_hits[e * 4 + k], sub_dirs[e * 4 + k], 0.25);
      const double amplitude = std::abs(S[0]);
      if (amplitude < options_.min_amplitude || amplitude_sum > options_.saturation_amplitude) continue;
      if (cos_centre < cos_max) continue;
      // Phase noise: Fankhauser's axial sigma on a reference target at this range and angle,
      // larger as the pixel's return is weaker than that target's (sigma_phase ~ 1 / amplitude).
      std::array<double, 3> phase;
      const double z_centre = centre.range * rays_cam_[i].z();
      const double sigma_ref = kinectAxialSigma(options_, z_centre, std::acos(std::min(1.0, cos_centre)));
      const double a_ref = options_.reference_nir * cos_centre / (centre.range * centre.range);
      for (int k = 0; k < 3; ++k) {
        phase[k] = std::arg(S[k]);
        if (options_.noise && std::abs(S[k]) > 0) {
          const double sigma_phase = sigma_ref * 4 * M_PI * std::sqrt(f2) / kSpeedOfLight * a_ref / std::abs(S[k]);
          phase[k] += sigma_phase * gaussian(frame_seed ^ (std::uint64_t(i) * 3 + k) * 0x9E3779B97F4A7C15ULL);
        }
      }
      const TofDecoded d = decodeTofPhases(phase, options_.max_unwrap_residual_m);
      if (!d.valid) continue;
      const double z = d.range_m * rays_cam_[i].z();
      if (z < options_.min_range_m || z > options_.max_range_m) continue;
      out[u] = static_cast<float>(z);
    }
  });
  // The driver's edge filter: a pixel whose depth lies between its neighbours' (some nearer,
  // some farther, by more than 1 % or 5 mm) is a mixed return and is dropped.
  if (options_.edge_filter) {
    depth_m = cv::Mat(H, W, CV_32FC1, cv::Scalar(0));
    tbb::parallel_for(0, H, [&](int v) {
      for (int u = 0; u < W; ++u) {
        const float z = decoded.at<float>(v, u);
        if (z <= 0) continue;
        const float tau = std::max(0.005f, 0.01f * z);
        bool nearer = false, farther = false;
        for (int dv = -1; dv <= 1; ++dv)
          for (int du = -1; du <= 1; ++du) {
            const int uu = u + du, vv = v + dv;
            if ((du == 0 && dv == 0) || uu < 0 || vv < 0 || uu >= W || vv >= H) continue;
            const float q = decoded.at<float>(vv, uu);
            if (q <= 0) continue;
            nearer |= q < z - tau;
            farther |= q > z + tau;
          }
        if (!(nearer && farther)) depth_m.at<float>(v, u) = z;
      }
    });
  } else {
    depth_m = decoded;
  }
}

}  // namespace scanbench
