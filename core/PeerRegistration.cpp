#include "core/PeerRegistration.hpp"

#include "core/Pose.hpp"

#include <pcl/console/print.h>
#include <pcl/filters/voxel_grid.h>
#include <pcl/point_types.h>
#include <pcl/registration/gicp.h>
#include <pcl/registration/icp.h>
#include <pcl/registration/ndt.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <opencv2/features2d.hpp>
#include <opencv2/imgproc.hpp>
#include <random>
#include <stdexcept>

namespace scanbench {

const std::vector<std::string>& registrationMethodNames() {
  static const std::vector<std::string> names = {"ours", "pcl_icp", "pcl_gicp", "pcl_ndt", "thesis"};
  return names;
}

std::string registrationMethodName(RegistrationMethod method) {
  return registrationMethodNames().at(static_cast<std::size_t>(method));
}

RegistrationMethod parseRegistrationMethod(const std::string& name) {
  const auto& names = registrationMethodNames();
  const auto it = std::find(names.begin(), names.end(), name);
  if (it == names.end()) {
    std::string known;
    for (const auto& n : names) known += (known.empty() ? "" : ", ") + n;
    throw std::invalid_argument("unknown registration method '" + name + "' (known: " + known + ")");
  }
  return static_cast<RegistrationMethod>(it - names.begin());
}

bool PeerOptions::IsValid(std::string* error) const {
  if (!(voxel_m > 0) || !(max_correspondence_m > 0) || max_iterations < 1 ||
      !(ndt_resolution_m > 0) || !(ndt_step_m > 0) || !(sift_ratio > 0 && sift_ratio <= 1) ||
      ransac_iterations < 1 || !(ransac_inlier_m > 0) || min_feature_inliers < 3 ||
      !(min_feature_inlier_fraction >= 0 && min_feature_inlier_fraction <= 1)) {
    if (error)
      *error = "peer options: voxel, gates, NDT resolution and step > 0, ratio in (0, 1], "
               "RANSAC iterations >= 1, min feature inliers >= 3, inlier fraction in [0, 1] required";
    return false;
  }
  return true;
}

namespace {

using Cloud = pcl::PointCloud<pcl::PointNormal>;

/// Both cameras' points (with normals) in the rig's cart frame, voxel-filtered.
Cloud::Ptr toPcl(const RigView& view, double voxel_m) {
  Cloud::Ptr all(new Cloud);
  for (std::size_t c = 0; c < view.clouds.size(); ++c) {
    const Eigen::Isometry3f T = view.T_cart_cam[c].cast<float>();
    const OrganizedCloud& oc = view.clouds[c];
    for (std::size_t i = 0; i < oc.points.size(); ++i) {
      if (!oc.has_normal[i]) continue;
      const Eigen::Vector3f p = T * oc.points[i];
      const Eigen::Vector3f n = T.linear() * oc.normals[i];
      pcl::PointNormal q;
      q.x = p.x(), q.y = p.y(), q.z = p.z();
      q.normal_x = n.x(), q.normal_y = n.y(), q.normal_z = n.z();
      all->push_back(q);
    }
  }
  Cloud::Ptr out(new Cloud);
  if (all->empty()) return out;  // PCL's grid overflows its voxel count on an empty cloud's bounds
  pcl::VoxelGrid<pcl::PointNormal> grid;
  const float leaf = static_cast<float>(voxel_m);
  grid.setLeafSize(leaf, leaf, leaf);
  grid.setInputCloud(all);
  grid.filter(*out);
  return out;
}

pcl::PointCloud<pcl::PointXYZ>::Ptr xyz(const Cloud& cloud) {
  pcl::PointCloud<pcl::PointXYZ>::Ptr out(new pcl::PointCloud<pcl::PointXYZ>);
  out->reserve(cloud.size());
  for (const auto& p : cloud) out->push_back(pcl::PointXYZ(p.x, p.y, p.z));
  return out;
}

Eigen::Matrix4f toMatrix(const Eigen::Isometry3d& T) { return T.matrix().cast<float>(); }

Eigen::Isometry3d fromMatrix(const Eigen::Matrix4f& M) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.matrix() = M.cast<double>();
  return orthonormalized(T);
}

/// SIFT keypoints with a 3-D point, in a deterministic order (OpenCV's detector gathers them
/// from threads), and their descriptors.
struct Features {
  std::vector<Eigen::Vector3d> points;   ///< cart frame
  cv::Mat descriptors;
};

Features siftFeatures(const RigView& view, std::size_t camera, cv::SIFT& sift) {
  Features f;
  const OrganizedCloud& oc = view.clouds[camera];
  if (oc.bgr.empty()) return f;
  cv::Mat gray;
  cv::cvtColor(oc.bgr, gray, cv::COLOR_BGR2GRAY);
  std::vector<cv::KeyPoint> keypoints;
  sift.detect(gray, keypoints);
  keypoints.erase(std::remove_if(keypoints.begin(), keypoints.end(),
                                 [&](const cv::KeyPoint& k) {
                                   const int u = static_cast<int>(std::lround(k.pt.x));
                                   const int v = static_cast<int>(std::lround(k.pt.y));
                                   return u < 0 || v < 0 || u >= oc.width || v >= oc.height ||
                                          !oc.valid[oc.index(u, v)];
                                 }),
                  keypoints.end());
  std::sort(keypoints.begin(), keypoints.end(), [](const cv::KeyPoint& a, const cv::KeyPoint& b) {
    if (a.pt.y != b.pt.y) return a.pt.y < b.pt.y;
    if (a.pt.x != b.pt.x) return a.pt.x < b.pt.x;
    if (a.size != b.size) return a.size < b.size;
    return a.angle < b.angle;
  });
  if (keypoints.empty()) return f;
  sift.compute(gray, keypoints, f.descriptors);
  for (const auto& k : keypoints) {
    const int i = oc.index(static_cast<int>(std::lround(k.pt.x)), static_cast<int>(std::lround(k.pt.y)));
    f.points.push_back(view.T_cart_cam[camera] * oc.points[i].cast<double>());
  }
  return f;
}

/// Thesis stage 1: SIFT matches between the same camera of both frames, RANSAC rigid fit of
/// their 3-D points. Returns the source-cart -> target-cart transform, or false.
bool featureGuess(const RigView& source, const RigView& target, const PeerOptions& o,
                  Eigen::Isometry3d* T_tgt_src, PeerDiagnostics* d) {
  cv::Ptr<cv::SIFT> sift = cv::SIFT::create();
  cv::BFMatcher matcher(cv::NORM_L2);
  std::vector<Eigen::Vector3d> P, Q;  // source, target (cart frames)
  for (std::size_t c = 0; c < source.clouds.size(); ++c) {
    const Features fs = siftFeatures(source, c, *sift);
    const Features ft = siftFeatures(target, c, *sift);
    if (fs.points.size() < 2 || ft.points.size() < 2) continue;
    std::vector<std::vector<cv::DMatch>> knn;
    matcher.knnMatch(fs.descriptors, ft.descriptors, knn, 2);
    for (const auto& m : knn) {
      if (m.size() < 2 || m[0].distance > o.sift_ratio * m[1].distance) continue;
      P.push_back(fs.points[m[0].queryIdx]);
      Q.push_back(ft.points[m[0].trainIdx]);
    }
  }
  d->feature_matches = static_cast<int>(P.size());
  if (static_cast<int>(P.size()) < o.min_feature_inliers) return false;

  auto fit = [&](const std::vector<int>& idx) {
    Eigen::Matrix3Xd A(3, idx.size()), B(3, idx.size());
    for (std::size_t k = 0; k < idx.size(); ++k) A.col(k) = P[idx[k]], B.col(k) = Q[idx[k]];
    Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
    T.matrix() = Eigen::umeyama(A, B, false);
    return T;
  };
  auto inliers = [&](const Eigen::Isometry3d& T) {
    std::vector<int> in;
    for (std::size_t k = 0; k < P.size(); ++k)
      if ((T * P[k] - Q[k]).norm() < o.ransac_inlier_m) in.push_back(static_cast<int>(k));
    return in;
  };
  std::mt19937 rng(12345);  // fixed: same frames, same answer
  std::uniform_int_distribution<int> pick(0, static_cast<int>(P.size()) - 1);
  std::vector<int> best;
  for (int it = 0; it < o.ransac_iterations; ++it) {
    const int a = pick(rng), b = pick(rng), c = pick(rng);
    if (a == b || b == c || a == c) continue;
    // Degenerate (nearly collinear) samples give no rotation.
    if ((P[b] - P[a]).cross(P[c] - P[a]).norm() < 1e-4) continue;
    std::vector<int> in = inliers(fit({a, b, c}));
    if (in.size() > best.size()) best = std::move(in);
  }
  if (static_cast<int>(best.size()) < o.min_feature_inliers ||
      double(best.size()) < o.min_feature_inlier_fraction * double(P.size()))
    return false;
  const Eigen::Isometry3d T = fit(best);
  d->feature_inliers = static_cast<int>(inliers(T).size());
  *T_tgt_src = T;
  return true;
}

/// Runs a PCL registration (target <- source) from `start`; returns its final transform.
template <typename Registration, typename CloudPtr>
Eigen::Matrix4f align(Registration& reg, const CloudPtr& source, const CloudPtr& target,
                      const Eigen::Matrix4f& start, bool* converged) {
  reg.setInputSource(source);
  reg.setInputTarget(target);
  typename CloudPtr::element_type aligned;
  reg.align(aligned, start);
  *converged = reg.hasConverged();
  return reg.getFinalTransformation();
}

/// ICP (point-to-plane or point-to-point) with the peers' gate and iterations; convergence left
/// to the iteration count (PCL compares its epsilon with the squared step, NOTES.md).
template <typename Icp>
Icp& configureIcp(Icp& icp, const PeerOptions& o) {
  icp.setMaxCorrespondenceDistance(o.max_correspondence_m);
  icp.setMaximumIterations(o.max_iterations);
  icp.setTransformationEpsilon(1e-12);
  icp.setEuclideanFitnessEpsilon(1e-12);
  return icp;
}

template <typename Ndt>
Ndt& configureNdt(Ndt& ndt, const PeerOptions& o) {
  ndt.setResolution(static_cast<float>(o.ndt_resolution_m));
  ndt.setStepSize(o.ndt_step_m);
  ndt.setTransformationEpsilon(1e-5);
  ndt.setMaximumIterations(o.max_iterations);
  return ndt;
}

}  // namespace

RegistrationResult registerPeer(RegistrationMethod method, const RigView& source,
                                const RigView& target, const Eigen::Isometry3d& T_map_cart_target,
                                const Eigen::Isometry3d& T_map_cart_init, const PeerOptions& o,
                                const IcpOptions& verdict, PeerDiagnostics* diagnostics) {
  if (method == RegistrationMethod::kOurs)
    throw std::invalid_argument("registerPeer: 'ours' is registerToFrame");
  // PCL's own console messages ("not enough correspondences") would duplicate the failure this
  // function reports; keep them quiet.
  static const bool quiet = [] {
    pcl::console::setVerbosityLevel(pcl::console::L_ALWAYS);
    return true;
  }();
  (void)quiet;
  PeerDiagnostics local;
  PeerDiagnostics& d = diagnostics ? *diagnostics : local;
  d = PeerDiagnostics{};
  // Both clouds in their own cart frames; the PCL methods solve for target-cart <- source-cart.
  const Cloud::Ptr src = toPcl(source, o.voxel_m);
  const Cloud::Ptr tgt = toPcl(target, o.voxel_m);
  d.source_points = static_cast<int>(src->size());
  d.target_points = static_cast<int>(tgt->size());
  const Eigen::Isometry3d guess = T_map_cart_target.inverse() * T_map_cart_init;
  Eigen::Isometry3d rel = guess;
  bool converged = false;
  if (src->size() >= 12 && tgt->size() >= 12) {
    const Eigen::Matrix4f start = toMatrix(guess);
    Eigen::Matrix4f result = start;
    switch (method) {
      case RegistrationMethod::kPclIcp: {
        pcl::IterativeClosestPointWithNormals<pcl::PointNormal, pcl::PointNormal> icp;
        result = align(configureIcp(icp, o), src, tgt, start, &converged);
        break;
      }
      case RegistrationMethod::kPclGicp: {
        pcl::GeneralizedIterativeClosestPoint<pcl::PointXYZ, pcl::PointXYZ> gicp;
        gicp.setMaxCorrespondenceDistance(o.max_correspondence_m);
        gicp.setMaximumIterations(o.max_iterations);
        gicp.setTransformationEpsilon(1e-8);
        result = align(gicp, xyz(*src), xyz(*tgt), start, &converged);
        break;
      }
      case RegistrationMethod::kPclNdt: {
        pcl::NormalDistributionsTransform<pcl::PointXYZ, pcl::PointXYZ> ndt;
        result = align(configureNdt(ndt, o), xyz(*src), xyz(*tgt), start, &converged);
        break;
      }
      case RegistrationMethod::kThesis: {
        Eigen::Isometry3d feature_guess;
        const bool features = featureGuess(source, target, o, &feature_guess, &d);
        const auto s = xyz(*src), t = xyz(*tgt);
        pcl::IterativeClosestPoint<pcl::PointXYZ, pcl::PointXYZ> icp;  // point-to-point (eq. 3.8)
        bool icp_converged = false, ndt_converged = false;
        const Eigen::Matrix4f after_icp = align(configureIcp(icp, o), s, t,
                                                features ? toMatrix(feature_guess) : start, &icp_converged);
        pcl::NormalDistributionsTransform<pcl::PointXYZ, pcl::PointXYZ> ndt;
        result = align(configureNdt(ndt, o), s, t, after_icp, &ndt_converged);
        converged = icp_converged && ndt_converged;
        break;
      }
      case RegistrationMethod::kOurs:
        break;
    }
    rel = fromMatrix(result);
  }
  d.converged = converged;
  RegistrationResult r =
      evaluateToFrame(source, target, T_map_cart_target, T_map_cart_target * rel, verdict);
  if (!rel.matrix().allFinite()) {
    r.T_map_cart = T_map_cart_init;
    r.ok = false;
    r.failure = registrationMethodName(method) + " returned a non-finite transform";
  } else if (!converged && r.ok) {
    r.ok = false;
    r.failure = registrationMethodName(method) + " did not converge";
  }
  return r;
}

}  // namespace scanbench
