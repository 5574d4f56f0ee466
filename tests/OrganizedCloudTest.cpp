// Normals near edges: a small raised block (a spike's head seen from 0.8 m) keeps few normals
// with the full windows alone; the edge windows give the map most of it, pointing the right way,
// and never as registration's planar points.
#include <gtest/gtest.h>

#include <opencv2/core.hpp>
#include <cstring>
#include <limits>
#include <random>

#include "core/CameraModel.hpp"

#include "core/OrganizedCloud.hpp"

namespace scanbench {
namespace {

TEST(OrganizedCloud, EdgeWindowsGiveNormalsOnSmallRaisedBlocks) {
  PinholeCamera camera;
  camera.k1 = camera.k2 = camera.k3 = 0.0;
  // A plane 0.8 m away, a block 12 x 12 pixels (2.6 cm) standing 25 mm out of it.
  cv::Mat depth(camera.height, camera.width, CV_32FC1, cv::Scalar(0.8f));
  const cv::Rect block(250, 200, 12, 12);
  depth(block).setTo(0.775f);

  NormalOptions full_only;
  full_only.edge_radius_px = 0;
  const OrganizedCloud before = makeOrganizedCloud(depth, camera, full_only);
  NormalOptions with_edges;
  with_edges.edge_radius_px = 1;
  const OrganizedCloud after = makeOrganizedCloud(depth, camera, with_edges);
  int normals_before = 0, normals_after = 0, edge = 0;
  for (int v = block.y; v < block.y + block.height; ++v)
    for (int u = block.x; u < block.x + block.width; ++u) {
      const int i = after.index(u, v);
      normals_before += before.has_normal[i];
      EXPECT_EQ(before.edge_normal[i], 0);
      EXPECT_EQ(after.has_normal[i], before.has_normal[i]);  // the full windows' are as they were
      if (!after.edge_normal[i]) continue;
      ++edge;
      EXPECT_FALSE(after.planar[i]);
      // Seen from the camera, the block's top faces it: -z in the camera frame.
      EXPECT_LT(after.normals[i].z(), -0.95f) << u << ", " << v;
    }
  for (int v = block.y; v < block.y + block.height; ++v)
    for (int u = block.x; u < block.x + block.width; ++u)
      normals_after += after.has_normal[after.index(u, v)] || after.edge_normal[after.index(u, v)];
  EXPECT_GT(edge, 0);
  EXPECT_GE(normals_after, 2 * std::max(1, normals_before)) << normals_before << " -> " << normals_after;
  EXPECT_GE(normals_after, 64);  // of the block's 144 pixels
}

// The normals and flags against their definition, window by window, at pixels all over a
// noisy tilted plane with a raised block and holes: near the borders, the block's edges, the
// holes, and the rows where the windows' bands meet.
TEST(OrganizedCloud, NormalsAndFlagsFollowTheirWindowsEverywhere) {
  PinholeCamera camera;  // with the default unit's distortion
  std::mt19937 rng(7);
  std::normal_distribution<float> noise(0.0f, 0.001f);
  std::uniform_real_distribution<float> unit(0.0f, 1.0f);
  cv::Mat depth(camera.height, camera.width, CV_32FC1);
  for (int v = 0; v < depth.rows; ++v)
    for (int u = 0; u < depth.cols; ++u) {
      float z = 0.8f + 0.0004f * u - 0.0002f * v + noise(rng);
      if (u >= 200 && u < 260 && v >= 150 && v < 190) z -= 0.02f;
      if (unit(rng) < 0.003f) z = 0.0f;
      depth.at<float>(v, u) = z;
    }
  const NormalOptions o;
  const OrganizedCloud cloud = makeOrganizedCloud(depth, camera, o);
  const auto rays = sharedPixelRays(camera);
  const int r = o.window_radius_px, w = depth.cols, h = depth.rows;
  const auto point = [&](int u, int v) {
    const double d = depth.at<float>(v, u);
    const Eigen::Vector2f& ray = (*rays)[v * w + u];
    return Eigen::Vector3d(ray.x() * d, ray.y() * d, d);
  };
  // The window's mean and spread about the plane of `n` when it lies in the image, is
  // complete and edge-free.
  const auto window = [&](int u, int v, Eigen::Vector3d* mean, Eigen::Matrix3d* cov) {
    if (u - r < 0 || v - r < 0 || u + r >= w || v + r >= h) return false;
    Eigen::Vector3d s = Eigen::Vector3d::Zero();
    Eigen::Matrix3d ss = Eigen::Matrix3d::Zero();
    for (int b = v - r; b <= v + r; ++b)
      for (int a = u - r; a <= u + r; ++a) {
        if (!(depth.at<float>(b, a) > 0)) return false;
        const Eigen::Vector3d p = point(a, b);
        s += p;
        ss += p * p.transpose();
      }
    const double n = (2 * r + 1) * (2 * r + 1);
    *mean = s / n;
    *cov = ss / n - *mean * mean->transpose();
    return (*cov)(2, 2) <= o.max_depth_std_m * o.max_depth_std_m;
  };
  int normals = 0, planar = 0, checked = 0;
  std::uniform_int_distribution<int> pu(0, w - 1), pv(0, h - 1);
  for (int k = 0; k < 6000; ++k) {
    // Half of them on the rows around where 32-row bands meet.
    const int u = pu(rng), v = k % 2 ? pv(rng) : std::clamp(32 * (1 + k % 13) + k % 5 - 2, 0, h - 1);
    const int i = cloud.index(u, v);
    Eigen::Vector3d l, rg, up, dn, m;
    Eigen::Matrix3d c;
    const bool expect_normal = depth.at<float>(v, u) > 0 && window(u - r, v, &l, &c) && window(u + r, v, &rg, &c) &&
                               window(u, v - r, &up, &c) && window(u, v + r, &dn, &c);
    ASSERT_EQ(cloud.has_normal[i] != 0, expect_normal) << u << ", " << v;
    ++checked;
    if (!expect_normal) continue;
    ++normals;
    Eigen::Vector3d n = (rg - l).cross(dn - up).normalized();
    if (n.dot(point(u, v)) > 0) n = -n;
    EXPECT_LT((cloud.normals[i].cast<double>() - n).norm(), 1e-6) << u << ", " << v;
    bool expect_planar = false;
    if (window(u, v, &m, &c)) {
      const double spread = n.dot(c * n), limit = o.max_plane_residual_m * o.max_plane_residual_m;
      if (std::abs(spread - limit) < 1e-9 * limit) continue;  // on the limit: either
      expect_planar = spread <= limit;
    }
    EXPECT_EQ(cloud.planar[i] != 0, expect_planar) << u << ", " << v;
    planar += expect_planar;
  }
  // Enough of each kind to mean something.
  EXPECT_GT(normals, checked / 2);
  EXPECT_GT(planar, normals / 3);
  EXPECT_LT(planar, normals);
}

// The SIMD passes (points four pixels at a time; the windows four bands of rows in the lanes of
// one AVX2 register) against the scalar ones, bit for bit: a tilted, noisy plane with a step, a
// rough patch, holes, a row and columns of NaNs, negative depths and an infinity, so that
// windows pass and fail everywhere, at band joins and image borders.
TEST(OrganizedCloud, SimdPassesAreTheScalarOnesBitForBit) {
  PinholeCamera camera;
  std::mt19937 rng(19);
  std::normal_distribution<float> noise(0.0f, 0.0015f);
  std::uniform_real_distribution<float> unit(0.0f, 1.0f);
  cv::Mat depth(camera.height, camera.width, CV_32FC1);
  for (int v = 0; v < depth.rows; ++v)
    for (int u = 0; u < depth.cols; ++u) {
      float z = 0.75f + 0.0005f * u + 0.0003f * v + 0.02f * std::sin(0.05f * u) + noise(rng);
      if (u > 300 && v > 100 && v < 300) z += 0.05f;  // a step: edges
      if (u < 150 && v > 200) z += 3.0f * noise(rng);  // rough: windows not planar
      if (unit(rng) < 0.002f) z = 0.0f;
      if (v == 64 || (u > 40 && u < 44)) z = std::numeric_limits<float>::quiet_NaN();
      if (v > 380 && u < 100) z = -1.0f;
      if (v == 200 && u == 250) z = std::numeric_limits<float>::infinity();
      depth.at<float>(v, u) = z;
    }
  NormalOptions simd, scalar;
  simd.plane_points = scalar.plane_points = true;
  scalar.simd = false;
  const OrganizedCloud a = makeOrganizedCloud(depth, camera, simd), b = makeOrganizedCloud(depth, camera, scalar);
  ASSERT_EQ(a.points.size(), b.points.size());
  ASSERT_EQ(a.plane_points.size(), b.plane_points.size());
  int normals = 0, planar = 0, first_bad = -1;
  for (std::size_t i = 0; i < a.points.size(); ++i) {
    const bool same = a.valid[i] == b.valid[i] && a.has_normal[i] == b.has_normal[i] && a.planar[i] == b.planar[i] &&
                      std::memcmp(a.points[i].data(), b.points[i].data(), sizeof(float) * 3) == 0 &&
                      std::memcmp(a.normals[i].data(), b.normals[i].data(), sizeof(float) * 3) == 0 &&
                      std::memcmp(a.plane_points[i].data(), b.plane_points[i].data(), sizeof(float) * 3) == 0;
    if (!same && first_bad < 0) first_bad = static_cast<int>(i);
    normals += b.has_normal[i], planar += b.planar[i];
  }
  EXPECT_EQ(first_bad, -1) << "pixel (" << first_bad % camera.width << ", " << first_bad / camera.width << "): has "
                           << int(a.has_normal[std::max(first_bad, 0)]) << " / " << int(b.has_normal[std::max(first_bad, 0)])
                           << ", planar " << int(a.planar[std::max(first_bad, 0)]) << " / "
                           << int(b.planar[std::max(first_bad, 0)]) << ", normal "
                           << a.normals[std::max(first_bad, 0)].transpose() << " / "
                           << b.normals[std::max(first_bad, 0)].transpose();
  EXPECT_GT(normals, int(a.points.size()) / 2);
  EXPECT_GT(planar, normals / 4);
  EXPECT_LT(planar, normals);
}

// Plane points: on a tilted plane each planar pixel's ray meets its window's plane where the
// plane is, noise or none; with the sensor's noise along the rays they lie several times
// closer to the true plane than the points do. Off by default.
TEST(OrganizedCloud, PlanePointsLieOnTheWindowsPlane) {
  PinholeCamera camera;  // with the default unit's distortion
  const auto rays = sharedPixelRays(camera);
  const Eigen::Vector3d n = Eigen::Vector3d(0.2, -0.5, -1.0).normalized();  // facing the camera
  const double c = n.dot(Eigen::Vector3d(0, 0, 0.9));
  std::mt19937 rng(11);
  std::normal_distribution<double> noise(0.0, 0.0015);
  cv::Mat exact(camera.height, camera.width, CV_32FC1), noisy(camera.height, camera.width, CV_32FC1);
  for (int v = 0; v < camera.height; ++v)
    for (int u = 0; u < camera.width; ++u) {
      const Eigen::Vector2f& ray = (*rays)[v * camera.width + u];
      const double d = c / n.dot(Eigen::Vector3d(ray.x(), ray.y(), 1.0));
      exact.at<float>(v, u) = float(d);
      noisy.at<float>(v, u) = float(d + noise(rng));
    }
  EXPECT_TRUE(makeOrganizedCloud(exact, camera).plane_points.empty());
  NormalOptions o;
  o.plane_points = true;
  const OrganizedCloud clean = makeOrganizedCloud(exact, camera, o);
  ASSERT_EQ(clean.plane_points.size(), clean.points.size());
  int planar = 0;
  for (std::size_t i = 0; i < clean.points.size(); ++i) {
    if (!clean.planar[i]) {
      EXPECT_EQ(clean.plane_points[i], Eigen::Vector3f::Zero());
      continue;
    }
    ++planar;
    ASSERT_LT((clean.plane_points[i] - clean.points[i]).norm(), 2e-6f) << i;
  }
  EXPECT_GT(planar, int(clean.points.size()) / 2);
  const OrganizedCloud cloud = makeOrganizedCloud(noisy, camera, o);
  double raw2 = 0, plane2 = 0;
  int count = 0;
  for (std::size_t i = 0; i < cloud.points.size(); ++i) {
    if (!cloud.planar[i]) continue;
    const double e_raw = n.dot(cloud.points[i].cast<double>()) - c;
    const double e_plane = n.dot(cloud.plane_points[i].cast<double>()) - c;
    raw2 += e_raw * e_raw, plane2 += e_plane * e_plane, ++count;
  }
  ASSERT_GT(count, int(cloud.points.size()) / 2);
  const double raw = std::sqrt(raw2 / count), plane = std::sqrt(plane2 / count);
  EXPECT_GT(raw, 0.0008);           // the noise along the rays, seen along the normal
  EXPECT_LT(plane, raw / 5) << raw;  // the window's 49 points: 1/7 of it
}

TEST(OrganizedCloud, AnUndistortedGridHoldsTheRawPointsWithoutTheLensDistortion) {
  // A tilted plane through the default unit's lens: on the undistorted grid every point is a
  // raw pixel's own point, found where it projects through the undistorted pinhole, and the
  // plane's normal is the same; the color goes where its pixel does.
  PinholeCamera camera;
  ASSERT_TRUE(camera.hasDistortion());
  const auto rays = sharedPixelRays(camera);
  const Eigen::Vector3d n = Eigen::Vector3d(0.3, -0.4, -1.0).normalized();
  const double c = n.dot(Eigen::Vector3d(0, 0, 0.85));
  cv::Mat depth(camera.height, camera.width, CV_32FC1), bgr(camera.height, camera.width, CV_8UC3);
  for (int v = 0; v < camera.height; ++v)
    for (int u = 0; u < camera.width; ++u) {
      const Eigen::Vector2f& ray = (*rays)[v * camera.width + u];
      depth.at<float>(v, u) = float(c / n.dot(Eigen::Vector3d(ray.x(), ray.y(), 1.0)));
      bgr.at<cv::Vec3b>(v, u) = cv::Vec3b(u & 255, v & 255, (u >> 8) | ((v >> 8) << 4));  // the pixel, encoded
    }
  NormalOptions o;
  o.undistorted_grid = true;
  const OrganizedCloud raw = makeOrganizedCloud(depth, camera);
  const OrganizedCloud grid = makeOrganizedCloud(depth, camera, o);
  const PinholeCamera pinhole = cloudCamera(camera, o);
  EXPECT_FALSE(pinhole.hasDistortion());
  EXPECT_EQ(pinhole.fx, camera.fx);
  const cv::Mat colors = toCloudGrid(bgr, camera, o);
  ASSERT_EQ(grid.points.size(), raw.points.size());
  int valid = 0, raw_valid = 0, normals = 0;
  double worst_px = 0, mean_px = 0, worst_normal = 0;
  for (int v = 0; v < grid.height; ++v)
    for (int u = 0; u < grid.width; ++u) {
      const int i = grid.index(u, v);
      raw_valid += raw.valid[i];
      if (!grid.valid[i]) continue;
      ++valid;
      // The raw pixel the grid pixel holds, read back from its color.
      const cv::Vec3b k = colors.at<cv::Vec3b>(v, u);
      const int ru = k[0] | ((k[2] & 15) << 8), rv = k[1] | ((k[2] >> 4) << 8);
      ASSERT_TRUE(raw.valid[raw.index(ru, rv)]);
      ASSERT_EQ(grid.points[i], raw.points[raw.index(ru, rv)]) << u << "," << v;
      const Eigen::Vector2d px = pinhole.project(grid.points[i].cast<double>());
      worst_px = std::max(worst_px, (px - Eigen::Vector2d(u, v)).norm());
      mean_px += (px - Eigen::Vector2d(u, v)).norm();
      if (grid.has_normal[i]) {
        ++normals;
        worst_normal = std::max(worst_normal, (grid.normals[i].cast<double>() - n).norm());
      }
    }
  // Half a raw pixel off, on average; in the corners, where the lens squeezes the image most, up to a pixel.
  EXPECT_LT(mean_px / valid, 0.45);
  EXPECT_LT(worst_px, 1.1);
  EXPECT_GT(valid, raw_valid * 9 / 10);
  EXPECT_GT(normals, valid * 9 / 10);
  EXPECT_LT(worst_normal, 1e-4);
  // Without distortion the grid is the image's own.
  const PinholeCamera plain = camera.undistorted();
  const OrganizedCloud a = makeOrganizedCloud(depth, plain), b = makeOrganizedCloud(depth, plain, o);
  EXPECT_EQ(a.points, b.points);
  EXPECT_EQ(a.normals, b.normals);
  EXPECT_EQ(a.planar, b.planar);
  EXPECT_EQ(cv::norm(toCloudGrid(bgr, plain, o), bgr, cv::NORM_INF), 0.0);
  EXPECT_TRUE(toCloudGrid(cv::Mat(), camera, o).empty());
}

}  // namespace
}  // namespace scanbench
