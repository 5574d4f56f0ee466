#pragma once
/// An orthographic top view of a world (shaded albedo), for looking at scenes.
#include <opencv2/core.hpp>

#include "scenes/World.hpp"
#include "sim/RayCaster.hpp"

namespace scanbench {

/// Renders x in [x0, x1], y in [y0, y1] looking straight down at `metres_per_pixel`; image
/// rows run from +y (top) to -y, columns along +x. Background white.
cv::Mat renderTopView(const World& world, const RayCaster& caster, double x0, double x1,
                      double y0, double y1, double metres_per_pixel);

/// A top view drawn piece by piece (the tiles of a long world): each draw keeps, per pixel, the
/// highest surface seen so far.
class TopViewCanvas {
 public:
  TopViewCanvas(double x0, double x1, double y0, double y1, double metres_per_pixel);
  /// Draws the pixels over [bx0, bx1] x [by0, by1] (world x, y) from `caster`.
  void draw(const World& world, const RayCaster& caster, double bx0, double bx1, double by0, double by1);
  const cv::Mat& image() const { return image_; }

 private:
  double x0_, y1_, mpp_;
  cv::Mat image_, top_;  ///< CV_8UC3 shaded albedo; CV_32F height of what is drawn
};

}  // namespace scanbench
