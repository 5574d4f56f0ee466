#include "bench/Open3dPeers.hpp"

#include <omp.h>
#include <open3d/geometry/PointCloud.h>
#include <open3d/pipelines/registration/GeneralizedICP.h>
#include <open3d/pipelines/registration/Registration.h>
#include <open3d/pipelines/registration/TransformationEstimation.h>

#include "core/Pose.hpp"

namespace scanbench {
namespace {

std::shared_ptr<open3d::geometry::PointCloud> toOpen3d(const RigView& view) {
  auto cloud = std::make_shared<open3d::geometry::PointCloud>();
  for (std::size_t c = 0; c < view.clouds.size(); ++c) {
    const OrganizedCloud& oc = view.clouds[c];
    const Eigen::Isometry3d& T = view.T_cart_cam[c];
    for (std::size_t i = 0; i < oc.points.size(); ++i) {
      if (!oc.has_normal[i]) continue;
      cloud->points_.push_back(T * oc.points[i].cast<double>());
      cloud->normals_.push_back(T.linear() * oc.normals[i].cast<double>());
    }
  }
  return cloud->VoxelDownSample(0.01);
}

}  // namespace

RegistrationResult registerOpen3d(Open3dMethod method, const RigView& source, const RigView& target,
                                  const Eigen::Isometry3d& T_map_cart_target,
                                  const Eigen::Isometry3d& T_map_cart_init, int threads,
                                  const IcpOptions& verdict, int* source_points) {
  namespace reg = open3d::pipelines::registration;
  omp_set_num_threads(threads);
  const auto src = toOpen3d(source), tgt = toOpen3d(target);
  if (source_points) *source_points = static_cast<int>(src->points_.size());
  const Eigen::Matrix4d guess = (T_map_cart_target.inverse() * T_map_cart_init).matrix();
  const reg::ICPConvergenceCriteria criteria(1e-8, 1e-8, 50);
  reg::RegistrationResult r;
  if (method == Open3dMethod::kPointToPlane)
    r = reg::RegistrationICP(*src, *tgt, 0.02, guess, reg::TransformationEstimationPointToPlane(), criteria);
  else
    r = reg::RegistrationGeneralizedICP(*src, *tgt, 0.02, guess,
                                        reg::TransformationEstimationForGeneralizedICP(), criteria);
  Eigen::Isometry3d rel = Eigen::Isometry3d::Identity();
  rel.matrix() = r.transformation_;
  return evaluateToFrame(source, target, T_map_cart_target, T_map_cart_target * orthonormalized(rel), verdict);
}

}  // namespace scanbench
