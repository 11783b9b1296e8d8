// No viscosity term: the scene's name for the absence of one, and a term that adds nothing.
#pragma once

#include <string_view>

#include "server/engine/terms/term_set.h"
#include "server/engine/types.h"

namespace sph {

struct NoViscosityParams {
  static constexpr std::string_view kName = "none";
  static constexpr std::string_view kDoc = "no viscosity term";
  template <class V>
  void visit(V&) {}
};

struct NoViscosity {
  using Params = NoViscosityParams;
  static constexpr bool kPairTerm = false;  // the pair loops leave it out
  static NoViscosity compile(const Params&, const TermContext&) { return {}; }
};

}  // namespace sph
