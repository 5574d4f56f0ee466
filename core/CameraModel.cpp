#include "core/CameraModel.hpp"

namespace scanbench {

bool PinholeCamera::IsValid(std::string* error) const {
  if (width <= 0 || height <= 0) {
    if (error) *error = "image size must be positive";
    return false;
  }
  if (!(fx > 0 && fy > 0)) {
    if (error) *error = "focal lengths must be positive";
    return false;
  }
  return true;
}

}  // namespace scanbench
