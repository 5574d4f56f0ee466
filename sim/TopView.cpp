#include "sim/TopView.hpp"

#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>

namespace scanbench {

cv::Mat renderTopView(const World& world, const RayCaster& caster, double x0, double x1,
                      double y0, double y1, double mpp) {
  const int w = std::max(1, static_cast<int>(std::ceil((x1 - x0) / mpp)));
  const int h = std::max(1, static_cast<int>(std::ceil((y1 - y0) / mpp)));
  cv::Mat image(h, w, CV_8UC3, cv::Scalar(255, 255, 255));
  const Eigen::Vector3f down(0, 0, -1);
  const float z_top = 10.0f;
  // Sun from the south-west, elevation 45 deg: relief shows as shading.
  const Eigen::Vector3f light = Eigen::Vector3f(-1, -1, 1.4f).normalized();
  tbb::parallel_for(0, h, [&](int r) {
    cv::Vec3b* row = image.ptr<cv::Vec3b>(r);
    for (int c = 0; c < w; ++c) {
      const Eigen::Vector3f origin(float(x0 + (c + 0.5) * mpp), float(y1 - (r + 0.5) * mpp), z_top);
      const RayHit hit = caster.castRayHit(origin, down, 20.0f);
      if (hit.range <= 0) continue;
      const Material& m = world.materials[world.mesh.materials[hit.triangle]];
      Eigen::Vector3f n = hit.normal;
      if (n.z() < 0) n = -n;
      const float shade = 0.35f + 0.65f * std::max(0.0f, n.dot(light));
      for (int k = 0; k < 3; ++k)
        row[c][k] = gammaEncode8(m.albedo_rgb[2 - k] * shade);
    }
  });
  return image;
}

}  // namespace scanbench
