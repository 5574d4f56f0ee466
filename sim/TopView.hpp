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

}  // namespace scanbench
