// The cubic spline kernel (Monaghan & Lattanzio 1985) in the lecture's normalisation.
//
// SPH smoothing kernels have compact support of radius h (the lecture's convention: W = 0 for
// |r| >= h, q = |r| / h). Each offers W(r) and grad_factor(r) = (1/r) dW/dr, so that grad W(r_vec)
// = grad_factor(|r|) * r_vec: the factor is finite at r = 0, which keeps the pair loops free of a
// division by |r| and of a special case for coincident particles; and branch-free twins W_simd,
// grad_factor_simd for the vectorised pair loops.
#pragma once

#include <algorithm>
#include <cmath>
#include <numbers>
#include <string_view>

#include "server/engine/terms/term_set.h"
#include "server/engine/types.h"

namespace sph {

struct CubicSplineParams {
  static constexpr std::string_view kName = "cubic_spline";
  static constexpr std::string_view kDoc = "the lecture's cubic spline (Monaghan & Lattanzio 1985)";
  template <class V>
  void visit(V&) {}
};

// Cubic spline (Monaghan & Lattanzio 1985) in the lecture's form:
//   W = sigma_d * { 6(q^3 - q^2) + 1   for 0 <= q <= 1/2
//                 { 2(1 - q)^3         for 1/2 < q <= 1
//   sigma_1 = 4/(3h), sigma_2 = 40/(7 pi h^2), sigma_3 = 8/(pi h^3).
template <int Dim>
class CubicSpline {
 public:
  static_assert(Dim >= 1 && Dim <= 3);
  using Params = CubicSplineParams;
  static CubicSpline compile(const Params&, const TermContext& c) { return CubicSpline(c.h); }

  explicit CubicSpline(Real h = 1) : h_(h), inv_h_(1 / h) {
    constexpr Real pi = std::numbers::pi;
    if constexpr (Dim == 1) sigma_ = 4.0 / (3.0 * h);
    if constexpr (Dim == 2) sigma_ = 40.0 / (7.0 * pi * h * h);
    if constexpr (Dim == 3) sigma_ = 8.0 / (pi * h * h * h);
    grad_scale_ = sigma_ * inv_h_ * inv_h_;
  }
  Real support() const { return h_; }
  // Its square lattice is not a stable rest state (the pairing instability: a tank at rest
  // rearranges by about half a spacing within a second, tests/engine/hydrostatic_test.cc), so
  // compile_scene() does not divide its gradient by the lattice's factor (sampling.h).
  static constexpr bool kStableLattice = false;
  // Multiplies every gradient (grad_factor, grad_factor_simd) by `s`; W is unchanged
  // (compile_scene divides by lattice_gradient_factor, sampling.h).
  void scale_gradient(Real s) { grad_scale_ *= s; }

  Real W(Real r) const {
    const Real q = r * inv_h_;
    if (q <= 0.5) return sigma_ * (6 * q * q * (q - 1) + 1);
    if (q < 1) {
      const Real s = 1 - q;
      return sigma_ * 2 * s * s * s;
    }
    return 0;
  }

  // (1/r) dW/dr.
  Real grad_factor(Real r) const {
    const Real q = r * inv_h_;
    if (q <= 0.5) return grad_scale_ * (18 * q - 12);
    if (q < 1) {
      const Real s = 1 - q;
      return -6 * grad_scale_ * s * s / q;
    }
    return 0;
  }

  // Branch-free forms of W and grad_factor for vectorised pair loops: the same functions (equal
  // up to rounding), 0 from r = h on. W = sigma (2 (1-q)_+^3 - 8 (1/2-q)_+^3) is the piecewise
  // form above in one expression.
  Real W_simd(Real r) const {
    const Real q = r * inv_h_;
    const Real s = std::max<Real>(1 - q, 0), t = std::max<Real>(Real{0.5} - q, 0);
    return sigma_ * (2 * s * s * s - 8 * t * t * t);
  }
  Real grad_factor_simd(Real r) const {
    const Real q = r * inv_h_;
    const Real s = std::max<Real>(1 - q, 0);
    const Real inner = grad_scale_ * (18 * q - 12);
    const Real outer = -6 * grad_scale_ * s * s / std::max<Real>(q, 0.5);
    return q <= 0.5 ? inner : outer;
  }

 private:
  Real h_, inv_h_, sigma_ = 0, grad_scale_ = 0;
};

}  // namespace sph
