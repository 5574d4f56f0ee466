// Normals near edges: a small raised block (a spike's head seen from 0.8 m) keeps few normals
// with the full windows alone; the edge windows give the map most of it, pointing the right way,
// and never as registration's planar points.
#include <gtest/gtest.h>

#include <opencv2/core.hpp>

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

}  // namespace
}  // namespace scanbench
