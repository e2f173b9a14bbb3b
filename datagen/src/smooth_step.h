#pragma once

#include <algorithm>

namespace stride::datagen {

/// 0 below 0, 1 above 1, a smooth cubic in between (zero slope at both ends).
inline double SmoothStep(double s) {
  s = std::clamp(s, 0.0, 1.0);
  return s * s * (3.0 - 2.0 * s);
}

}  // namespace stride::datagen
