#include "scenes/World.hpp"

#include <algorithm>
#include <array>
#include <cmath>

namespace scanbench {

std::uint8_t gammaEncode8(double linear) {
  static const std::array<std::uint8_t, 4097> table = [] {
    std::array<std::uint8_t, 4097> t{};
    for (int i = 0; i <= 4096; ++i)
      t[i] = static_cast<std::uint8_t>(std::lround(255.0 * std::pow(i / 4096.0, 1 / 2.2)));
    return t;
  }();
  return table[static_cast<int>(std::lround(std::clamp(linear, 0.0, 1.0) * 4096.0))];
}

double RailGeometry::railDip(double station) const {
  if (!(joint_dip_m > 0) || joint_x_m.empty()) return 0.0;
  const double half = joint_dip_length_m / 2;
  // Joints are sorted and further apart than a dip: at most the nearest one reaches here.
  const auto it = std::lower_bound(joint_x_m.begin(), joint_x_m.end(), station - half);
  if (it == joint_x_m.end() || std::abs(station - *it) >= half) return 0.0;
  return -0.5 * joint_dip_m * (1 + std::cos(M_PI * (station - *it) / half));
}

}  // namespace scanbench
