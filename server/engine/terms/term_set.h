// The machinery of physics terms.
//
// A physics term is one unit: a header in terms/ holding its scene part (Params: the parameters a
// scene gives, with their units, ranges and rules, schema.h), the compiled term (its constants,
// made once by compile() from the Params and the TermContext), its contribution to the pair loops
// and, where it has one, its time-step limit. A TermSet lists the alternatives of one kind (the
// viscosities, the kernels, ...) in term_sets.h: the scene's choice is a std::variant of their
// Params, the model's a std::variant of the compiled terms, in the same order.
//
// dispatch() lifts runtime choices to compile-time ones: it calls f with the compiled terms the
// model holds and with each flag as std::bool_constant, so each combination of terms a scene
// can name is its own instantiation and a term a scene does not have is not in the code that
// runs (not even a branch per pair).
#pragma once

#include <cstddef>
#include <type_traits>
#include <utility>
#include <variant>

#include "server/engine/types.h"

namespace sph {

// What a term's compile() may read: the scene's facts that come before the terms.
struct TermContext {
  int dimension = 2;
  Real h = 0;        // support radius, m
  Real l = 0;        // smoothing length h / 2, m (the time-step criteria's length)
  Real eps_h2 = 0;   // 0.01 l^2, the pair terms' regulariser of 1 / r^2, m^2
  Real spacing = 0;  // the largest fluid spacing, m
  Real rho0 = 0;     // kg/m^d
  Real c0 = 0;       // speed of sound at rest, m/s (0 until the equation of state is compiled)
  Vec3 gravity;      // m/s^2
  bool clamp_negative_pressure = true;
};

// Terms of one kind that do not depend on the dimension.
template <class... T>
struct TermSet {
  using Choice = std::variant<typename T::Params...>;  // the scene's
  using Compiled = std::variant<T...>;                 // the model's

  static Compiled compile(const Choice& choice, const TermContext& context) {
    return compile_index<0>(choice, context);
  }

 private:
  template <size_t I>
  static Compiled compile_index(const Choice& choice, const TermContext& context) {
    using Term = std::variant_alternative_t<I, Compiled>;
    if constexpr (I + 1 < sizeof...(T)) {
      if (choice.index() != I) return compile_index<I + 1>(choice, context);
    }
    return Compiled(std::in_place_index<I>, Term::compile(std::get<I>(choice), context));
  }
};

// Terms of one kind that are templates of the dimension (the kernels).
template <template <int> class... T>
struct DimTermSet {
  using Choice = std::variant<typename T<2>::Params...>;
  template <int Dim>
  using Compiled = std::variant<T<Dim>...>;

  template <int Dim>
  static Compiled<Dim> compile(const Choice& choice, const TermContext& context) {
    return compile_index<Dim, 0>(choice, context);
  }

 private:
  template <int Dim, size_t I>
  static Compiled<Dim> compile_index(const Choice& choice, const TermContext& context) {
    using Term = std::variant_alternative_t<I, Compiled<Dim>>;
    if constexpr (I + 1 < std::variant_size_v<Compiled<Dim>>) {
      if (choice.index() != I) return compile_index<Dim, I + 1>(choice, context);
    }
    return Compiled<Dim>(std::in_place_index<I>, Term::compile(std::get<I>(choice), context));
  }
};

// A flag as a choice of two compile-time values.
using Flag = std::variant<std::false_type, std::true_type>;
inline Flag lift(bool b) { return b ? Flag(std::true_type{}) : Flag(std::false_type{}); }

namespace internal {
template <class T>
const T& as_choice(const T& variant) {
  return variant;
}
inline Flag as_choice(bool b) { return lift(b); }
}  // namespace internal

// f(terms..., flags...) with every variant argument's held term and every bool argument as
// std::bool_constant.
template <class F, class... A>
decltype(auto) dispatch(F&& f, const A&... choices) {
  return std::visit(std::forward<F>(f), internal::as_choice(choices)...);
}

}  // namespace sph
