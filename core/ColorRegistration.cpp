#include "core/ColorRegistration.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <vector>

namespace scanbench {

cv::Mat registerColorToDepth(const cv::Mat& depth_m, const PinholeCamera& depth_camera,
                             const cv::Mat& color_bgr, const ColorCameraCalibration& color,
                             const ColorRegistrationOptions& options) {
  CV_Assert(depth_m.type() == CV_32FC1 && color_bgr.type() == CV_8UC3);
  CV_Assert(depth_m.cols == depth_camera.width && depth_m.rows == depth_camera.height);
  CV_Assert(color_bgr.cols == color.intrinsics.width && color_bgr.rows == color.intrinsics.height);
  const int W = depth_m.cols, H = depth_m.rows;
  const auto rays = sharedPixelRays(depth_camera);
  const Eigen::Isometry3f T_color_depth = color.T_depth_color.inverse().cast<float>();
  const PinholeCamera& K = color.intrinsics;
  // Where each depth pixel lands in the color image, and its depth there.
  std::vector<Eigen::Vector2f> at(static_cast<std::size_t>(W) * H);
  std::vector<float> z_color(at.size(), 0.0f);
  const int cell = std::max(1, options.cell_px);
  const int zw = (K.width + cell - 1) / cell, zh = (K.height + cell - 1) / cell;
  std::vector<float> zbuffer(static_cast<std::size_t>(zw) * zh, std::numeric_limits<float>::infinity());
  const auto cellOf = [&](const Eigen::Vector2f& px) {
    const int cu = static_cast<int>(std::floor((px.x() + 0.5f) / cell));
    const int cv = static_cast<int>(std::floor((px.y() + 0.5f) / cell));
    return (cu < 0 || cv < 0 || cu >= zw || cv >= zh) ? -1 : cv * zw + cu;
  };
  for (int v = 0; v < H; ++v) {
    const float* row = depth_m.ptr<float>(v);
    for (int u = 0; u < W; ++u) {
      const float d = row[u];
      const std::size_t i = std::size_t(v) * W + u;
      if (!(d > 0) || !std::isfinite(d)) continue;
      const Eigen::Vector3f p = T_color_depth * Eigen::Vector3f((*rays)[i].x() * d, (*rays)[i].y() * d, d);
      if (p.z() <= 0.05f) continue;
      at[i] = K.project(p.cast<double>()).cast<float>();
      const int c = cellOf(at[i]);
      if (c < 0) continue;
      z_color[i] = p.z();
      zbuffer[c] = std::min(zbuffer[c], p.z());
    }
  }
  cv::Mat out(H, W, CV_8UC3, cv::Scalar(0, 0, 0));
  for (int v = 0; v < H; ++v) {
    cv::Vec3b* row = out.ptr<cv::Vec3b>(v);
    for (int u = 0; u < W; ++u) {
      const std::size_t i = std::size_t(v) * W + u;
      const float z = z_color[i];
      if (!(z > 0)) continue;
      const float gap = std::max(float(options.min_gap_m), float(options.rel_gap) * z);
      if (z > zbuffer[cellOf(at[i])] + gap) continue;  // hidden from the color camera
      // Bilinear sample.
      const float x = std::clamp(at[i].x(), 0.0f, float(K.width - 1));
      const float y = std::clamp(at[i].y(), 0.0f, float(K.height - 1));
      const int x0 = std::min(int(x), K.width - 2), y0 = std::min(int(y), K.height - 2);
      const float fx = x - x0, fy = y - y0;
      const cv::Vec3b* r0 = color_bgr.ptr<cv::Vec3b>(y0);
      const cv::Vec3b* r1 = color_bgr.ptr<cv::Vec3b>(y0 + 1);
      for (int ch = 0; ch < 3; ++ch) {
        const float value = (1 - fy) * ((1 - fx) * r0[x0][ch] + fx * r0[x0 + 1][ch]) +
                            fy * ((1 - fx) * r1[x0][ch] + fx * r1[x0 + 1][ch]);
        row[u][ch] = static_cast<uchar>(std::lround(value));
      }
    }
  }
  return out;
}

}  // namespace scanbench
