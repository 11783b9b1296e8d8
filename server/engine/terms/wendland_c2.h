// The Wendland (1995) C2 kernel: the scene's name for it. The kernel itself is WendlandC2<Dim>
// (kernels.h).
#pragma once

#include <string_view>

namespace sph {

struct WendlandC2Params {
  static constexpr std::string_view kName = "wendland_c2";
  static constexpr std::string_view kDoc = "Wendland (1995) C2, Dehnen & Aly (2012) normalisation";
  template <class V>
  void visit(V&) {}
};

}  // namespace sph
