// No viscosity term: the scene's name for the absence of one.
#pragma once

#include <string_view>

namespace sph {

struct NoViscosityParams {
  static constexpr std::string_view kName = "none";
  static constexpr std::string_view kDoc = "no viscosity term";
  template <class V>
  void visit(V&) {}
};

}  // namespace sph
