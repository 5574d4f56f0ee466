#include "sim/TopView.hpp"

#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>

namespace scanbench {

TopViewCanvas::TopViewCanvas(double x0, double x1, double y0, double y1, double mpp)
    : x0_(x0), y1_(y1), mpp_(mpp) {
  const int w = std::max(1, static_cast<int>(std::ceil((x1 - x0) / mpp)));
  const int h = std::max(1, static_cast<int>(std::ceil((y1 - y0) / mpp)));
  image_ = cv::Mat(h, w, CV_8UC3, cv::Scalar(255, 255, 255));
  top_ = cv::Mat(h, w, CV_32F, cv::Scalar(-1e30f));
}

void TopViewCanvas::draw(const World& world, const RayCaster& caster, double bx0, double bx1, double by0,
                         double by1) {
  const Eigen::Vector3f down(0, 0, -1);
  const float z_top = 10.0f;
  // Sun from the south-west, elevation 45 deg: relief shows as shading.
  const Eigen::Vector3f light = Eigen::Vector3f(-1, -1, 1.4f).normalized();
  const int c0 = std::max(0, static_cast<int>(std::floor((bx0 - x0_) / mpp_)));
  const int c1 = std::min(image_.cols - 1, static_cast<int>(std::ceil((bx1 - x0_) / mpp_)));
  const int r0 = std::max(0, static_cast<int>(std::floor((y1_ - by1) / mpp_)));
  const int r1 = std::min(image_.rows - 1, static_cast<int>(std::ceil((y1_ - by0) / mpp_)));
  tbb::parallel_for(r0, r1 + 1, [&](int r) {
    cv::Vec3b* row = image_.ptr<cv::Vec3b>(r);
    float* top = top_.ptr<float>(r);
    for (int c = c0; c <= c1; ++c) {
      const Eigen::Vector3f origin(float(x0_ + (c + 0.5) * mpp_), float(y1_ - (r + 0.5) * mpp_), z_top);
      const RayHit hit = caster.castRayHit(origin, down, 20.0f);
      if (hit.range <= 0 || z_top - hit.range <= top[c]) continue;
      top[c] = z_top - hit.range;
      const Material& m = world.materials[hit.material];
      Eigen::Vector3f n = hit.normal;
      if (n.z() < 0) n = -n;
      const float shade = 0.35f + 0.65f * std::max(0.0f, n.dot(light));
      for (int k = 0; k < 3; ++k) row[c][k] = gammaEncode8(m.albedo_rgb[2 - k] * shade);
    }
  });
}

cv::Mat renderTopView(const World& world, const RayCaster& caster, double x0, double x1,
                      double y0, double y1, double mpp) {
  TopViewCanvas canvas(x0, x1, y0, y1, mpp);
  canvas.draw(world, caster, x0, x1, y0, y1);
  return canvas.image();
}

}  // namespace scanbench
