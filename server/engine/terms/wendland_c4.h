// The Wendland (1995) C4 kernel, in the normalisation of Dehnen & Aly (2012, table 1): smoother
// than C2 and free of the pairing instability at large neighbour numbers (their section 4), at the
// price of a wider support for the same smoothing.
//
// As every kernel (terms/cubic_spline.h): W(r), grad_factor(r) = (1/r) dW/dr (finite at r = 0)
// and their branch-free twins for the vectorised pair loops; compact support h, q = |r| / h.
#pragma once

#include <algorithm>
#include <cmath>
#include <numbers>
#include <string_view>

#include "server/engine/terms/term_set.h"
#include "server/engine/types.h"

namespace sph {

struct WendlandC4Params {
  static constexpr std::string_view kName = "wendland_c4";
  static constexpr std::string_view kDoc = "Wendland (1995) C4, Dehnen & Aly (2012) normalisation";
  template <class V>
  void visit(V&) {}
};

//   2D/3D: W = sigma_d (1 - q)^6 (1 + 6q + 35/3 q^2),  sigma_2 = 9/(pi h^2),
//          sigma_3 = 495/(32 pi h^3)
//   1D:    W = sigma_1 (1 - q)^5 (1 + 5q + 8q^2),  sigma_1 = 3/(2h)
// so that (1/r) dW/dr = -(56/3) sigma (1 + 5q)(1 - q)^5 / h^2 in 2D/3D and
// -14 sigma (1 + 4q)(1 - q)^4 / h^2 in 1D.
template <int Dim>
class WendlandC4 {
 public:
  static_assert(Dim >= 1 && Dim <= 3);
  using Params = WendlandC4Params;
  static WendlandC4 compile(const Params&, const TermContext& c) { return WendlandC4(c.h); }

  explicit WendlandC4(Real h = 1) : h_(h), inv_h_(1 / h) {
    constexpr Real pi = std::numbers::pi;
    if constexpr (Dim == 1) sigma_ = 3.0 / (2.0 * h);
    if constexpr (Dim == 2) sigma_ = 9.0 / (pi * h * h);
    if constexpr (Dim == 3) sigma_ = 495.0 / (32.0 * pi * h * h * h);
    grad_scale_ = sigma_ * inv_h_ * inv_h_;
  }
  Real support() const { return h_; }
  // Free of the pairing instability (Dehnen & Aly 2012): particles at rest keep their lattice, so
  // compile_scene() divides its gradient by the lattice's factor (lattice_gradient_factor).
  static constexpr bool kStableLattice = true;
  // Multiplies every gradient (grad_factor, grad_factor_simd) by `s`; W is unchanged
  // (compile_scene divides by lattice_gradient_factor, sampling.h).
  void scale_gradient(Real s) { grad_scale_ *= s; }

  Real W(Real r) const { return r * inv_h_ >= 1 ? 0 : W_simd(r); }
  Real grad_factor(Real r) const { return r * inv_h_ >= 1 ? 0 : grad_factor_simd(r); }

  // The polynomials with s = max(1 - q, 0): 0 from r = h on without a branch.
  Real W_simd(Real r) const {
    const Real q = r * inv_h_;
    const Real s = std::max<Real>(1 - q, 0), s2 = s * s;
    if constexpr (Dim == 1) return sigma_ * s2 * s2 * s * (1 + 5 * q + 8 * q * q);
    return sigma_ * s2 * s2 * s2 * (1 + 6 * q + (35.0 / 3.0) * q * q);
  }
  Real grad_factor_simd(Real r) const {
    const Real q = r * inv_h_;
    const Real s = std::max<Real>(1 - q, 0), s2 = s * s;
    if constexpr (Dim == 1) return -14 * grad_scale_ * (1 + 4 * q) * s2 * s2;
    return -(56.0 / 3.0) * grad_scale_ * (1 + 5 * q) * s2 * s2 * s;
  }

 private:
  Real h_, inv_h_, sigma_ = 0, grad_scale_ = 0;
};

}  // namespace sph
