// The cubic spline kernel (Monaghan & Lattanzio 1985) as the lecture normalises it: the scene's
// name for it. The kernel itself is CubicSpline<Dim> (kernels.h).
#pragma once

#include <string_view>

namespace sph {

struct CubicSplineParams {
  static constexpr std::string_view kName = "cubic_spline";
  static constexpr std::string_view kDoc = "the lecture's cubic spline (Monaghan & Lattanzio 1985)";
  template <class V>
  void visit(V&) {}
};

}  // namespace sph
