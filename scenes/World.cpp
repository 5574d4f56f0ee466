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

}  // namespace scanbench
