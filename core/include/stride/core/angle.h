#pragma once

#include <cmath>
#include <numbers>

namespace stride {

/// An angle wrapped to (-pi, pi] (DESIGN.md, "Frames"): std::remainder gives
/// [-pi, pi]; -pi becomes +pi.
inline double WrapAngle(double angle) noexcept {
  const double r = std::remainder(angle, 2.0 * std::numbers::pi);
  return r <= -std::numbers::pi ? r + 2.0 * std::numbers::pi : r;
}

}  // namespace stride
