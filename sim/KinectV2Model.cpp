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
  if (!(subframe_interval_ms >= 0 && subframe_interval_ms <= 30)) {
    if (error) *error = "subframe_interval_ms must be in [0, 30]";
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
  const double rest = M_PI / 2 - theta;
  const double g = theta * theta / (rest * rest);
  const double mm = o.noise_a0_mm + o.noise_a1_mm * z + o.noise_a2_mm * z * z +
                    o.noise_a3_mm * z * std::sqrt(z) * g;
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
  return render(caster, world, {T_world_cam, T_world_cam, T_world_cam}, t, camera, noise_seed, frame_key);
}

Frame KinectV2Model::render(const RayCaster& caster, const World& world,
                            const std::array<Eigen::Isometry3d, 3>& T_world_cam_at, double t, int camera,
                            std::uint64_t noise_seed, std::uint64_t frame_key) const {
  const Eigen::Isometry3d& T_world_cam = T_world_cam_at[0];
  const auto& K = options_.intrinsics;
  const Eigen::Matrix3f R = T_world_cam.linear().cast<float>();
  // Per-thread scratch kept across frames: fresh buffers of this size cost page faults.
  thread_local std::vector<Eigen::Vector3f> dirs_tls;
  std::vector<Eigen::Vector3f>& dirs = dirs_tls;  // lambdas run on other threads: bind the caller's
  dirs.resize(rays_cam_.size());
  for (std::size_t i = 0; i < dirs.size(); ++i) dirs[i] = R * rays_cam_[i];
  const Eigen::Vector3f origin = T_world_cam.translation().cast<float>();
  thread_local std::vector<RayHit> hits_tls;
  std::vector<RayHit>& hits = hits_tls;
  // Rays reach a little past the far limit so that the range check below decides.
  caster.castImage(origin, dirs, K.width, K.height, float(options_.max_range_m * 1.5), hits);

  Frame frame;
  frame.t = t;
  frame.camera = camera;
  frame.depth_m = cv::Mat(K.height, K.width, CV_32FC1, cv::Scalar(0));
  frame.bgr = cv::Mat(K.height, K.width, CV_8UC3, cv::Scalar(0, 0, 0));
  const double cos_max = std::cos(options_.max_incidence_deg * M_PI / 180);
  const bool tof = options_.model == "tof";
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
      if (tof) continue;  // decoded below from the pixel's phasors
      double z_meas = z;
      if (options_.noise) {
        const double theta = std::acos(std::min(1.0, cos_inc));
        z_meas += kinectAxialSigma(options_, z, theta) * gaussian(frame_seed ^ std::uint64_t(i) * 0x2545F4914F6CDD1DULL);
      }
      depth[u] = static_cast<float>(z_meas);
    }
  });
  if (tof) renderTofDepth(caster, world, T_world_cam_at, hits, frame_seed, frame.depth_m);
  return frame;
}

namespace {

/// Amplitude of one return: Lambertian NIR reflectance plus the mirror lobe towards the camera
/// (the emitter sits beside the lens), falling with the square of the range.
double returnAmplitude(const KinectV2Options& o, const Material& m, double range_m, double cos_inc) {
  const double specular = m.specular > 0 ? m.specular * o.specular_gain * std::pow(cos_inc, o.specular_exponent) : 0.0;
  return (m.nir_reflectivity * cos_inc + specular) / (range_m * range_m);
}

}  // namespace

void KinectV2Model::renderTofDepth(const RayCaster& caster, const World& world,
                                   const std::array<Eigen::Isometry3d, 3>& T_world_cam,
                                   const std::vector<RayHit>& hits, std::uint64_t frame_seed,
                                   cv::Mat& depth_m) const {
  const auto& K = options_.intrinsics;
  const int W = K.width, H = K.height;
  const Eigen::Matrix3f R = T_world_cam[0].linear().cast<float>();
  const Eigen::Vector3f origin = T_world_cam[0].translation().cast<float>();
  // Pixels at a depth edge get sub-rays over their footprint.
  thread_local std::vector<int> edge_pixels_tls;
  std::vector<int>& edge_pixels = edge_pixels_tls;
  edge_pixels.clear();
  if (options_.edge_subrays) {
    thread_local std::vector<std::uint8_t> edge_tls;
    std::vector<std::uint8_t>& edge = edge_tls;
    edge.assign(static_cast<std::size_t>(W) * H, 0);
    tbb::parallel_for(0, H, [&](int v) {
      for (int u = 0; u < W; ++u) {
        const float r = hits[v * W + u].range;
        for (const auto& [du, dv] : {std::pair{1, 0}, std::pair{-1, 0}, std::pair{0, 1}, std::pair{0, -1}}) {
          const int uu = u + du, vv = v + dv;
          if (uu < 0 || vv < 0 || uu >= W || vv >= H) continue;
          const float q = hits[vv * W + uu].range;
          if ((r > 0) != (q > 0) || std::abs(r - q) > std::max(0.01f, 0.02f * r)) edge[v * W + u] = 1;
        }
      }
    });
    for (int i = 0; i < W * H; ++i)
      if (edge[i]) edge_pixels.push_back(i);
  }
  thread_local std::vector<Eigen::Vector3f> sub_dirs_tls;
  std::vector<Eigen::Vector3f>& sub_dirs = sub_dirs_tls;
  sub_dirs.resize(edge_pixels.size() * 4);
  for (std::size_t e = 0; e < edge_pixels.size(); ++e)
    for (int k = 0; k < 4; ++k) sub_dirs[e * 4 + k] = R * subrays_cam_[edge_pixels[e] * 4 + k];
  thread_local std::vector<RayHit> sub_hits_tls;
  std::vector<RayHit>& sub_hits = sub_hits_tls;
  caster.castRays(origin, sub_dirs, float(options_.max_range_m * 1.5), sub_hits);
  // Each frequency's raw frames are captured at their own time: when the camera has moved in
  // between, its returns are cast again from where it was (the edge pixels stay those of the
  // first). Unmoved, all three share the first cast.
  struct Capture {
    const std::vector<RayHit>* hits;
    const std::vector<RayHit>* sub_hits;
    const std::vector<Eigen::Vector3f>* sub_dirs;
    Eigen::Matrix3f R;
  };
  std::array<Capture, 3> captures;
  thread_local std::array<std::vector<RayHit>, 2> moved_hits_tls, moved_sub_hits_tls;
  thread_local std::array<std::vector<Eigen::Vector3f>, 2> moved_dirs_tls, moved_sub_dirs_tls;
  auto& moved_hits = moved_hits_tls;
  auto& moved_sub_hits = moved_sub_hits_tls;
  auto& moved_dirs = moved_dirs_tls;
  auto& moved_sub_dirs = moved_sub_dirs_tls;
  for (int k = 0; k < 3; ++k) {
    if (k == 0 || T_world_cam[k].isApprox(T_world_cam[0], 1e-12)) {
      captures[k] = {&hits, &sub_hits, &sub_dirs, R};
      continue;
    }
    const Eigen::Matrix3f Rk = T_world_cam[k].linear().cast<float>();
    const Eigen::Vector3f ok = T_world_cam[k].translation().cast<float>();
    auto& dirs = moved_dirs[k - 1];
    dirs.resize(rays_cam_.size());
    for (std::size_t i = 0; i < dirs.size(); ++i) dirs[i] = Rk * rays_cam_[i];
    caster.castImage(ok, dirs, W, H, float(options_.max_range_m * 1.5), moved_hits[k - 1]);
    auto& sdirs = moved_sub_dirs[k - 1];
    sdirs.resize(sub_dirs.size());
    for (std::size_t e = 0; e < edge_pixels.size(); ++e)
      for (int q = 0; q < 4; ++q) sdirs[e * 4 + q] = Rk * subrays_cam_[edge_pixels[e] * 4 + q];
    caster.castRays(ok, sdirs, float(options_.max_range_m * 1.5), moved_sub_hits[k - 1]);
    captures[k] = {&moved_hits[k - 1], &moved_sub_hits[k - 1], &moved_sub_dirs[k - 1], Rk};
  }
  thread_local std::vector<int> edge_index_tls;
  std::vector<int>& edge_index = edge_index_tls;
  edge_index.assign(static_cast<std::size_t>(W) * H, -1);
  for (std::size_t e = 0; e < edge_pixels.size(); ++e) edge_index[edge_pixels[e]] = static_cast<int>(e);

  double f2 = 0;
  for (double f : kKinectFrequencies) f2 += f * f;
  const double cos_max = std::cos(options_.max_incidence_deg * M_PI / 180);
  thread_local cv::Mat decoded_tls;
  cv::Mat& decoded = decoded_tls;
  decoded.create(H, W, CV_32FC1);
  decoded.setTo(0);
  tbb::parallel_for(0, H, [&](int v) {
    float* out = decoded.ptr<float>(v);
    for (int u = 0; u < W; ++u) {
      const int i = v * W + u;
      const RayHit& centre = hits[i];
      if (centre.range <= 0) continue;
      const Eigen::Vector3f dir = R * rays_cam_[i];
      const double cos_centre = std::abs(double(centre.normal.dot(dir)));
      // The pixel's returns, summed as phasors, each frequency from its own capture. One
      // return (most pixels) needs no sum: its phase is its range's, its amplitude its own.
      double amplitude_sum = 0;
      std::array<double, 3> phase, magnitude;
      const int e = edge_index[i];
      for (int k = 0; k < 3; ++k) {
        const Capture& c = captures[k];
        if (e < 0) {
          const RayHit& h = (*c.hits)[i];
          const double cos_inc = std::abs(double(h.normal.dot(c.R * rays_cam_[i])));
          const double a = h.range > 0 ? returnAmplitude(options_, world.materials[h.material], h.range, cos_inc) : 0.0;
          phase[k] = tofPhase(h.range, kKinectFrequencies[k]);
          magnitude[k] = a;
          if (k == 0) amplitude_sum = a;
          continue;
        }
        std::complex<double> S = 0;
        for (int q = 0; q < 4; ++q) {
          const RayHit& h = (*c.sub_hits)[e * 4 + q];
          if (h.range <= 0) continue;
          const double cos_inc = std::abs(double(h.normal.dot((*c.sub_dirs)[e * 4 + q])));
          const double a = 0.25 * returnAmplitude(options_, world.materials[h.material], h.range, cos_inc);
          S += std::polar(a, tofPhase(h.range, kKinectFrequencies[k]));
          if (k == 0) amplitude_sum += a;
        }
        phase[k] = std::arg(S);
        magnitude[k] = std::abs(S);
      }
      const double amplitude = std::min({magnitude[0], magnitude[1], magnitude[2]});
      if (amplitude < options_.min_amplitude || amplitude_sum > options_.saturation_amplitude) continue;
      if (cos_centre < cos_max) continue;
      // Phase noise: Fankhauser's axial sigma on a reference target at this range and angle,
      // larger as the pixel's return is weaker than that target's (sigma_phase ~ 1 / amplitude).
      const double z_centre = centre.range * rays_cam_[i].z();
      const double sigma_ref = kinectAxialSigma(options_, z_centre, std::acos(std::min(1.0, cos_centre)));
      const double a_ref = options_.reference_nir * cos_centre / (centre.range * centre.range);
      // Three normals from two Box-Muller pairs keyed by the pixel.
      double normal[4];
      if (options_.noise) {
        for (int pair = 0; pair < 2; ++pair) {
          const std::uint64_t key = frame_seed ^ (std::uint64_t(i) * 2 + pair) * 0x9E3779B97F4A7C15ULL;
          const double u1 = uniform01(splitmix64(key)), u2 = uniform01(splitmix64(key ^ 0x5bd1e995ULL));
          const double radius = std::sqrt(-2.0 * std::log(u1));
          normal[2 * pair] = radius * std::cos(2.0 * M_PI * u2);
          normal[2 * pair + 1] = radius * std::sin(2.0 * M_PI * u2);
        }
      }
      for (int k = 0; k < 3; ++k)
        if (options_.noise && magnitude[k] > 0)
          phase[k] += sigma_ref * 4 * M_PI * std::sqrt(f2) / kSpeedOfLight * a_ref / magnitude[k] * normal[k];
      const TofDecoded d = decodeTofPhases(phase, options_.max_unwrap_residual_m);
      if (!d.valid) continue;
      const double z = d.range_m * rays_cam_[i].z();
      if (z < options_.min_range_m || z > options_.max_range_m) continue;
      out[u] = static_cast<float>(z);
    }
  });
  // The driver's edge filter: at a jump in depth (the 3 x 3 neighbourhood spans more than
  // edge_jump_m), a pixel lying between its neighbours (some nearer, some farther by more than
  // 1 % or 5 mm) is a mixed return and is dropped. Steep but continuous surfaces stay.
  if (options_.edge_filter) {
    depth_m = cv::Mat(H, W, CV_32FC1, cv::Scalar(0));
    tbb::parallel_for(0, H, [&](int v) {
      for (int u = 0; u < W; ++u) {
        const float z = decoded.at<float>(v, u);
        if (z <= 0) continue;
        const float tau = std::max(0.005f, 0.01f * z);
        bool nearer = false, farther = false;
        float lo = z, hi = z;
        for (int dv = -1; dv <= 1; ++dv)
          for (int du = -1; du <= 1; ++du) {
            const int uu = u + du, vv = v + dv;
            if ((du == 0 && dv == 0) || uu < 0 || vv < 0 || uu >= W || vv >= H) continue;
            const float q = decoded.at<float>(vv, uu);
            if (q <= 0) continue;
            nearer |= q < z - tau;
            farther |= q > z + tau;
            lo = std::min(lo, q), hi = std::max(hi, q);
          }
        const bool jump = hi - lo > float(options_.edge_jump_m);
        if (!(jump && nearer && farther)) depth_m.at<float>(v, u) = z;
      }
    });
  } else {
    decoded.copyTo(depth_m);  // the scratch stays with the thread
  }
}

}  // namespace scanbench
