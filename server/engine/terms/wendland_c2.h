// The Wendland (1995) C2 kernel.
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

struct WendlandC2Params {
  static constexpr std::string_view kName = "wendland_c2";
  static constexpr std::string_view kDoc = "Wendland (1995) C2, Dehnen & Aly (2012) normalisation";
  template <class V>
  void visit(V&) {}
};

// Wendland C2 (Wendland 1995), normalisation of Dehnen & Aly (2012):
//   2D/3D: W = sigma_d (1 - q)^4 (1 + 4q),  sigma_2 = 7/(pi h^2), sigma_3 = 21/(2 pi h^3)
//   1D:    W = sigma_1 (1 - q)^3 (1 + 3q),  sigma_1 = 5/(4h)
template <int Dim>
class WendlandC2 {
 public:
  static_assert(Dim >= 1 && Dim <= 3);
  using Params = WendlandC2Params;
  static WendlandC2 compile(const Params&, const TermContext& c) { return WendlandC2(c.h); }

  explicit WendlandC2(Real h = 1) : h_(h), inv_h_(1 / h) {
    constexpr Real pi = std::numbers::pi;
    if constexpr (Dim == 1) sigma_ = 5.0 / (4.0 * h);
    if constexpr (Dim == 2) sigma_ = 7.0 / (pi * h * h);
    if constexpr (Dim == 3) sigma_ = 21.0 / (2.0 * pi * h * h * h);
    grad_scale_ = sigma_ * inv_h_ * inv_h_;
  }
  Real support() const { return h_; }
  // Free of the pairing instability (Dehnen & Aly 2012): particles at rest keep their lattice, so
  // compile_scene() divides its gradient by the lattice's factor (lattice_gradient_factor).
  static constexpr bool kStableLattice = true;
  // Multiplies every gradient (grad_factor, grad_factor_simd) by `s`; W is unchanged
  // (compile_scene divides by lattice_gradient_factor, sampling.h).
  void scale_gradient(Real s) { grad_scale_ *= s; }

  Real W(Real r) const {
    const Real q = r * inv_h_;
    if (q >= 1) return 0;
    const Real s = 1 - q;
    if constexpr (Dim == 1) return sigma_ * s * s * s * (1 + 3 * q);
    const Real s2 = s * s;
    return sigma_ * s2 * s2 * (1 + 4 * q);
  }

  // (1/r) dW/dr: 1D -12 sigma (1-q)^2 / h^2; 2D/3D -20 sigma (1-q)^3 / h^2.
  Real grad_factor(Real r) const {
    const Real q = r * inv_h_;
    if (q >= 1) return 0;
    const Real s = 1 - q;
    if constexpr (Dim == 1) return -12 * grad_scale_ * s * s;
    return -20 * grad_scale_ * s * s * s;
  }

  // Branch-free forms for vectorised pair loops (as CubicSpline's).
  Real W_simd(Real r) const {
    const Real q = r * inv_h_;
    const Real s = std::max<Real>(1 - q, 0);
    if constexpr (Dim == 1) return sigma_ * s * s * s * (1 + 3 * q);
    const Real s2 = s * s;
    return sigma_ * s2 * s2 * (1 + 4 * q);
  }
  Real grad_factor_simd(Real r) const {
    const Real q = r * inv_h_;
    const Real s = std::max<Real>(1 - q, 0);
    if constexpr (Dim == 1) return -12 * grad_scale_ * s * s;
    return -20 * grad_scale_ * s * s * s;
  }

 private:
  Real h_, inv_h_, sigma_ = 0, grad_scale_ = 0;
};

}  // namespace sph
