#include "core/Registration.hpp"

#include <tbb/parallel_for.h>

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <cmath>

#include "core/PointMap.hpp"
#include "core/Pose.hpp"

namespace scanbench {

bool IcpOptions::IsValid(std::string* error) const {
  if (sample_stride_px.empty() || sample_stride_px.size() != max_correspondence_m.size()) {
    if (error) *error = "sample_stride_px and max_correspondence_m need one entry per level";
    return false;
  }
  for (std::size_t i = 0; i < sample_stride_px.size(); ++i) {
    if (sample_stride_px[i] < 1 || !(max_correspondence_m[i] > 0)) {
      if (error) *error = "strides must be >= 1 and correspondence gates > 0";
      return false;
    }
  }
  if (!photometric.IsValid(error)) return false;
  if (max_iterations_per_level < 1 || !(huber_m > 0) || !(coarse_stop_variances >= 0)) {
    if (error) *error = "max_iterations_per_level >= 1, huber_m > 0 and coarse_stop_variances >= 0 required";
    return false;
  }
  return true;
}

namespace {

using Vec6 = Eigen::Matrix<double, 6, 1>;
using Mat6 = Eigen::Matrix<double, 6, 6>;

/// Normal equations of one block of samples, whose rows are written in a frame rotated by `R`
/// from the map frame's axes (a frame association's target camera: its points need no
/// transform to the map; merging rotates the sums once a block).
struct Accumulator {
  Mat6 H = Mat6::Zero();
  Vec6 b = Vec6::Zero();
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();  ///< map axes from the rows' axes
  double sq_residual = 0.0;
  int correspondences = 0;
  int samples = 0;
  double photo_sq_residual = 0.0;   ///< color term, in metres (weighted)
  int photo_correspondences = 0;

  /// Adds r = n . (p - q) with the Jacobian of a left perturbation about `pivot`, all in the
  /// rows' frame.
  void add(const Eigen::Vector3d& p, const Eigen::Vector3d& q, const Eigen::Vector3d& n,
           const Eigen::Vector3d& pivot, double huber) {
    const double r = n.dot(p - q);
    addRow(p, n, r, pivot, huber);
    sq_residual += r * r;
    ++correspondences;
  }
  /// Adds a color residual r whose gradient in the map frame at the moving point p is `g`
  /// (so it has the point-to-plane Jacobian's form, g in place of n).
  void addPhotometric(const Eigen::Vector3d& p, const Eigen::Vector3d& g, double r,
                      const Eigen::Vector3d& pivot, double huber) {
    addRow(p, g, r, pivot, huber);
    photo_sq_residual += r * r;
    ++photo_correspondences;
  }
  void addRow(const Eigen::Vector3d& p, const Eigen::Vector3d& n, double r,
              const Eigen::Vector3d& pivot, double huber) {
    Vec6 J;
    J.head<3>() = (p - pivot).cross(n);
    J.tail<3>() = n;
    const double a = std::abs(r);
    const double w = a <= huber ? 1.0 : huber / a;
    // H += w J J^T, the upper half (merge() mirrors it); element by element as Eigen's
    // rankUpdate forms it, (w J_i) J_k, unrolled here where Eigen's call is not inlined.
    for (int i = 0; i < 6; ++i) {
      const double wj = w * J(i);
      for (int k = 0; k <= i; ++k) H(k, i) += wj * J(k);
    }
    b.noalias() += w * J * r;
  }
  /// Adds a block's sums (its upper half of H), rotated to this one's axes (the map's).
  void merge(const Accumulator& o) {
    Mat6 Ho = o.H;
    Ho.triangularView<Eigen::StrictlyLower>() = Ho.transpose();
    // J_map = diag(R, R) J_rows (the identity, exactly, for rows already in the map's axes).
    Mat6 B = Mat6::Zero();
    B.topLeftCorner<3, 3>() = o.R;
    B.bottomRightCorner<3, 3>() = o.R;
    H += B * Ho * B.transpose();
    b += B * o.b;
    sq_residual += o.sq_residual;
    correspondences += o.correspondences;
    samples += o.samples;
    photo_sq_residual += o.photo_sq_residual;
    photo_correspondences += o.photo_correspondences;
  }
};

/// Row bands of every camera's source image; blocks are fixed so that the reduction
/// order, and hence the result, does not depend on the thread count.
struct SampleBlock {
  int camera;
  int row_begin;
  int row_end;
};

std::vector<SampleBlock> makeBlocks(const RigView& source) {
  std::vector<SampleBlock> blocks;
  constexpr int kRowsPerBlock = 32;
  for (std::size_t c = 0; c < source.clouds.size(); ++c) {
    for (int v = 0; v < source.clouds[c].height; v += kRowsPerBlock)
      blocks.push_back({static_cast<int>(c), v, std::min(v + kRowsPerBlock, source.clouds[c].height)});
  }
  return blocks;
}

/// Calls f(i) for each planar source pixel of `block` on the stride grid, counting it as a
/// sample.
template <typename F>
void forEachSample(const OrganizedCloud& src, const SampleBlock& block, int stride, Accumulator& acc, F&& f) {
  for (int v = block.row_begin; v < block.row_end; ++v) {
    if (v % stride) continue;
    for (int u = 0; u < src.width; u += stride) {
      const int i = src.index(u, v);
      if (!src.planar[i]) continue;
      ++acc.samples;
      f(i);
    }
  }
}

/// One pass of association over every block at pose `T`, reduced in a fixed order.
template <typename Associate>
Accumulator accumulate(const std::vector<SampleBlock>& blocks, const Eigen::Isometry3d& T,
                       const IcpOptions& options, std::size_t level, bool color, Associate& associate) {
  std::vector<Accumulator> partial(blocks.size());
  tbb::parallel_for(std::size_t{0}, blocks.size(), [&](std::size_t i) {
    associate(blocks[i], T, options.sample_stride_px[level], options.max_correspondence_m[level], color,
              partial[i]);
  });
  Accumulator acc;
  for (const auto& p : partial) acc.merge(p);
  return acc;
}

/// Statistics and verdict of a solution from its last linearisation.
void conclude(const Accumulator& last, const IcpOptions& options, RegistrationResult& result) {
  result.correspondences = last.correspondences;
  result.inlier_ratio = last.samples > 0 ? double(last.correspondences) / last.samples : 0.0;
  result.rmse_m = last.correspondences > 0 ? std::sqrt(last.sq_residual / last.correspondences) : 0.0;
  result.photometric_correspondences = last.photo_correspondences;
  result.photometric_rmse_m =
      last.photo_correspondences > 0 ? std::sqrt(last.photo_sq_residual / last.photo_correspondences) : 0.0;
  result.H = last.H;
  if (last.correspondences > 0) {
    // Per correspondence, (omega [rad], v [m]): a direction no surface constrains has ~0.
    const Mat6 Hn = last.H / last.correspondences;
    result.min_information = Eigen::SelfAdjointEigenSolver<Mat6>(Hn).eigenvalues()(0);
  }
  result.ok = false;
  result.degenerate = false;
  if (last.correspondences < 12) {
    result.failure = "too few correspondences (" + std::to_string(last.correspondences) + ")";
  } else if (result.inlier_ratio < options.min_inlier_ratio) {
    result.failure = "inlier ratio " + std::to_string(result.inlier_ratio) + " below " +
                     std::to_string(options.min_inlier_ratio);
  } else if (result.rmse_m > options.max_rmse_m) {
    result.failure = "residual RMSE " + std::to_string(result.rmse_m * 1e3) + " mm above " +
                     std::to_string(options.max_rmse_m * 1e3) + " mm";
  } else if (result.min_information < options.min_information) {
    result.degenerate = true;
    result.failure = "ill-conditioned (min information " + std::to_string(result.min_information) + ")";
    if (result.prior_directions > 0)
      result.failure += ": " + std::to_string(result.prior_directions) + " directions kept from the prior";
  } else {
    result.failure.clear();
    result.ok = true;
  }
}

/// Gauss-Newton on SE(3) with a per-block association callback:
/// associate(block, T_map_cart, stride, gate, color, acc) adds the block's residuals to acc,
/// with the color term if `color`; associate.prepareColor() makes the color term ready and
/// says whether it can be used.
template <typename Associate>
RegistrationResult solve(const RigView& source, const Eigen::Isometry3d& T_init,
                         const IcpOptions& options, Associate&& associate) {
  RegistrationResult result;
  Eigen::Isometry3d T = T_init;
  Accumulator last;
  const auto blocks = makeBlocks(source);
  const PhotometricOptions& photo = options.photometric;
  bool color = photo.enabled() && !photo.only_when_degenerate && associate.prepareColor();
  bool color_tried = color;
  const int levels = static_cast<int>(options.sample_stride_px.size());
  for (int level = 0; level < levels; ++level) {
    int weak = 0;  // directions the last linearisation leaves to the prior
    for (int it = 0; it < options.max_iterations_per_level; ++it) {
      const Accumulator acc = accumulate(blocks, T, options, level, color, associate);
      last = acc;
      ++result.iterations;
      if (acc.correspondences < 12) break;
      Vec6 xi;
      if (options.degenerate_from_prior) {
        // Per correspondence, so that the threshold means the same at every level.
        const Eigen::SelfAdjointEigenSolver<Mat6> es(acc.H / acc.correspondences);
        xi.setZero();
        weak = 0;
        for (int k = 0; k < 6; ++k) {
          const double lambda = es.eigenvalues()(k);
          if (lambda < options.min_information) {
            ++weak;
            continue;
          }
          const Vec6 vk = es.eigenvectors().col(k);
          xi -= vk * (vk.dot(acc.b) / (lambda * acc.correspondences));
        }
        result.prior_directions = weak;
      } else {
        xi = acc.H.ldlt().solve(-acc.b);
        if (photo.enabled() && !color_tried)  // only the color switch below needs it
          weak = Eigen::SelfAdjointEigenSolver<Mat6>(acc.H / acc.correspondences).eigenvalues()(0) <
                 options.min_information;
      }
      if (!xi.allFinite()) break;
      const Eigen::Vector3d pivot = T.translation();
      Eigen::Isometry3d update = Eigen::Isometry3d::Identity();
      const double angle = xi.head<3>().norm();
      if (angle > 1e-12)
        update.linear() = Eigen::AngleAxisd(angle, xi.head<3>() / angle).toRotationMatrix();
      update.translation() = pivot + xi.tail<3>() - update.linear() * pivot;
      T = orthonormalized(update * T);
      if (angle + xi.tail<3>().norm() < options.convergence_step) break;
      // A coarser level is done once its step would lower the summed squared residual by less
      // than coarse_stop_variances of its residuals' variance: it then moves with the noise of
      // which pixels its few samples meet, not towards the minimum, which the finer levels
      // find.
      if (level + 1 < levels && xi.dot(acc.H * xi) < options.coarse_stop_variances * acc.sq_residual / acc.correspondences)
        break;
    }
    // The geometry alone leaves directions to the prior: the texture constrains them from the
    // next level on, or on the finest level again when that is the one that tells.
    if (photo.enabled() && !color_tried && weak > 0) {
      color_tried = true;
      color = associate.prepareColor();
      if (color && level + 1 == levels) --level;
    }
  }
  // Statistics at the solution (the last linearisation is at most one small step away).
  result.T_map_cart = T;
  conclude(last, options, result);
  return result;
}

/// Projective association of a source rig frame with the same cameras of a target rig frame.
struct FrameAssociation {
  const RigView& source;
  const RigView& target;
  const Eigen::Isometry3d& T_map_cart_target;
  const IcpOptions& options;

  /// Both frames' texture per camera where both have one (else null), made here, before the
  /// parallel association asks for them.
  std::vector<std::pair<const Texture*, const Texture*>> textures;

  /// Makes every camera's texture in both frames; true if some camera has it in both.
  bool prepareColor() {
    textures.assign(source.clouds.size(), {nullptr, nullptr});
    bool any = false;
    for (std::size_t c = 0; c < source.clouds.size(); ++c) {
      const Texture& s = source.clouds[c].texture(options.photometric);
      const Texture& t = target.clouds[c].texture(options.photometric);
      if (s.empty() || t.empty()) continue;
      textures[c] = {&s, &t};
      any = true;
    }
    return any;
  }

  void operator()(const SampleBlock& block, const Eigen::Isometry3d& T, int stride, double gate,
                  bool with_color, Accumulator& acc) const {
    const int c = block.camera;
    const OrganizedCloud& src = source.clouds[c];
    const OrganizedCloud& tgt = target.clouds[c];
    const PinholeCamera& K = target.intrinsics[c];
    const Eigen::Isometry3d T_map_src = T * source.T_cart_cam[c];
    const Eigen::Isometry3d T_map_tgt = T_map_cart_target * target.T_cart_cam[c];
    const Eigen::Isometry3d T_tgt_src = T_map_tgt.inverse() * T_map_src;
    // The rows in the target camera's frame: no point or normal moved to the map's.
    acc.R = T_map_tgt.linear();
    const Eigen::Vector3d pivot = T_map_tgt.inverse() * T.translation();
    const double gate2 = gate * gate;
    const PhotometricOptions& photo = options.photometric;
    const auto [tex_s, tex_t] = with_color ? textures[c] : std::pair<const Texture*, const Texture*>{};
    const bool color = tex_s && tex_t;
    // Both frames' plane points or neither's: a plane point lies off its measured point where
    // the window is curved or stepped, and one side alone shifts the frames apart (a trial:
    // 40 um vertically a pair).
    const bool plane = !src.plane_points.empty() && !tgt.plane_points.empty();
    const std::vector<Eigen::Vector3f>& src_points = plane ? src.plane_points : src.points;
    const std::vector<Eigen::Vector3f>& tgt_points = plane ? tgt.plane_points : tgt.points;
    forEachSample(src, block, stride, acc, [&](int i) {
      const Eigen::Vector3d p_src = src_points[i].cast<double>();
      const Eigen::Vector3d p_t = T_tgt_src * p_src;
      if (p_t.z() <= 0.05) return;
      const Eigen::Vector2d px = K.project(p_t);
      if (!(px.x() > -0.5 && px.y() > -0.5)) return;  // also NaN
      Eigen::Vector3d q_t, n_t;
      if (options.subpixel_target) {
        // The target's surface where the source point projects: its four pixels' points and
        // normals, bilinearly (all four on planar windows).
        const int u0 = static_cast<int>(px.x()), v0 = static_cast<int>(px.y());
        if (px.x() < 0 || px.y() < 0 || u0 + 1 >= tgt.width || v0 + 1 >= tgt.height) return;
        const double fu = px.x() - u0, fv = px.y() - v0;
        const double w4[4] = {(1 - fu) * (1 - fv), fu * (1 - fv), (1 - fu) * fv, fu * fv};
        const int j0 = tgt.index(u0, v0);
        const int j4[4] = {j0, j0 + 1, j0 + tgt.width, j0 + tgt.width + 1};
        q_t.setZero();
        n_t.setZero();
        for (int k = 0; k < 4; ++k) {
          if (!tgt.planar[j4[k]]) return;
          q_t += w4[k] * tgt_points[j4[k]].cast<double>();
          n_t += w4[k] * tgt.normals[j4[k]].cast<double>();
        }
        n_t.normalize();
      } else {
        const int tu = static_cast<int>(px.x() + 0.5);  // round half up, non-negative
        const int tv = static_cast<int>(px.y() + 0.5);
        if (tu >= tgt.width || tv >= tgt.height) return;
        const int j = tgt.index(tu, tv);
        if (!tgt.planar[j]) return;
        q_t = tgt_points[j].cast<double>();
        n_t = tgt.normals[j].cast<double>();
      }
      if ((p_t - q_t).squaredNorm() > gate2) return;
      const Eigen::Vector3d n_s = T_tgt_src.linear() * src.normals[i].cast<double>();
      if (n_s.dot(n_t) < options.min_normal_dot) return;
      acc.add(p_t, q_t, n_t, pivot, options.huber_m);
      if (!color) return;
      // r = w (I_t(pi(p_t)) - I_s(u_s)), I_t bilinear at the projection (Steinbruecker 2011,
      // Kerl 2013 on the high-passed log intensity).
      const float I_s = tex_s->value.at<float>(i / src.width, i % src.width);
      if (std::isnan(I_s)) return;
      const int u0 = static_cast<int>(std::floor(px.x())), v0 = static_cast<int>(std::floor(px.y()));
      if (u0 < 0 || v0 < 0 || u0 + 1 >= tgt.width || v0 + 1 >= tgt.height) return;
      const double a = px.x() - u0, bb = px.y() - v0;
      const double wts[4] = {(1 - a) * (1 - bb), a * (1 - bb), (1 - a) * bb, a * bb};
      const int du[4] = {0, 1, 0, 1}, dv[4] = {0, 0, 1, 1};
      double I_t = 0, g_u = 0, g_v = 0;
      for (int k = 0; k < 4; ++k) {
        const int uu = u0 + du[k], vv = v0 + dv[k];
        const float val = tex_t->value.at<float>(vv, uu);
        if (std::isnan(val)) return;
        I_t += wts[k] * val;
        g_u += wts[k] * tex_t->du.at<float>(vv, uu);
        g_v += wts[k] * tex_t->dv.at<float>(vv, uu);
      }
      const Eigen::Vector3d g_cam = K.projectJacobian(p_t).transpose() * Eigen::Vector2d(g_u, g_v);
      acc.addPhotometric(p_t, photo.weight_m * g_cam, photo.weight_m * (I_t - I_s), pivot, options.huber_m);
    });
  }
};

/// Nearest-neighbour association of a source rig frame with a point map (which has no texture).
struct MapAssociation {
  const RigView& source;
  const PointMap& map;
  const IcpOptions& options;

  bool prepareColor() const { return false; }

  void operator()(const SampleBlock& block, const Eigen::Isometry3d& T, int stride, double gate,
                  bool /*with_color*/, Accumulator& acc) const {
    const int c = block.camera;
    const OrganizedCloud& src = source.clouds[c];
    const Eigen::Isometry3d T_map_src = T * source.T_cart_cam[c];
    const Eigen::Vector3d pivot = T.translation();
    forEachSample(src, block, stride, acc, [&](int i) {
      const Eigen::Vector3d p = T_map_src * src.points[i].cast<double>();
      std::size_t k;
      double d2;
      if (!map.nearest(p, gate, &k, &d2)) return;
      const Eigen::Vector3d n = map.normal(k);
      const Eigen::Vector3d n_s = T_map_src.linear() * src.normals[i].cast<double>();
      if (n_s.dot(n) < options.min_normal_dot) return;
      acc.add(p, map.point(k), n, pivot, options.huber_m);
    });
  }
};

}  // namespace

RegistrationResult registerToFrame(const RigView& source, const RigView& target,
                                   const Eigen::Isometry3d& T_map_cart_target,
                                   const Eigen::Isometry3d& T_map_cart_init,
                                   const IcpOptions& options) {
  return solve(source, T_map_cart_init, options,
               FrameAssociation{source, target, T_map_cart_target, options, {}});
}

RegistrationResult evaluateToFrame(const RigView& source, const RigView& target,
                                   const Eigen::Isometry3d& T_map_cart_target,
                                   const Eigen::Isometry3d& T_map_cart,
                                   const IcpOptions& options) {
  RegistrationResult result;
  result.T_map_cart = T_map_cart;
  FrameAssociation associate{source, target, T_map_cart_target, options, {}};
  // Geometry only: the verdict on a peer's pose, whose method used no color term.
  const Accumulator acc = accumulate(makeBlocks(source), T_map_cart, options, options.sample_stride_px.size() - 1,
                                     false, associate);
  conclude(acc, options, result);
  return result;
}

RegistrationResult registerToMap(const RigView& source, const PointMap& map,
                                 const Eigen::Isometry3d& T_map_cart_init,
                                 const IcpOptions& options) {
  return solve(source, T_map_cart_init, options, MapAssociation{source, map, options});
}

}  // namespace scanbench
