// SPH smoothing kernels with compact support of radius h (the lecture's convention: W = 0 for
// |r| >= h, q = |r| / h).
//
// Each kernel offers W(r) and grad_factor(r) = (1/r) dW/dr, so that grad W(r_vec) =
// grad_factor(|r|) * r_vec. The factor is finite at r = 0, which keeps the pair loops free of a
// division by |r| and of a special case for coincident particles.
#pragma once

#include <algorithm>
#include <cmath>
#include <numbers>

#include "server/engine/types.h"

namespace sph {

// Cubic spline (Monaghan & Lattanzio 1985) in the lecture's form:
//   W = sigma_d * { 6(q^3 - q^2) + 1   for 0 <= q <= 1/2
//                 { 2(1 - q)^3         for 1/2 < q <= 1
//   sigma_1 = 4/(3h), sigma_2 = 40/(7 pi h^2), sigma_3 = 8/(pi h^3).
template <int Dim>
class CubicSpline {
 public:
  static_assert(Dim >= 1 && Dim <= 3);
  explicit CubicSpline(Real h = 1) : h_(h), inv_h_(1 / h) {
    constexpr Real pi = std::numbers::pi;
    if constexpr (Dim == 1) sigma_ = 4.0 / (3.0 * h);
    if constexpr (Dim == 2) sigma_ = 40.0 / (7.0 * pi * h * h);
    if constexpr (Dim == 3) sigma_ = 8.0 / (pi * h * h * h);
    grad_scale_ = sigma_ * inv_h_ * inv_h_;
  }
  Real support() const { return h_; }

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

// Wendland C2 (Wendland 1995), normalisation of Dehnen & Aly (2012):
//   2D/3D: W = sigma_d (1 - q)^4 (1 + 4q),  sigma_2 = 7/(pi h^2), sigma_3 = 21/(2 pi h^3)
//   1D:    W = sigma_1 (1 - q)^3 (1 + 3q),  sigma_1 = 5/(4h)
template <int Dim>
class WendlandC2 {
 public:
  static_assert(Dim >= 1 && Dim <= 3);
  explicit WendlandC2(Real h = 1) : h_(h), inv_h_(1 / h) {
    constexpr Real pi = std::numbers::pi;
    if constexpr (Dim == 1) sigma_ = 5.0 / (4.0 * h);
    if constexpr (Dim == 2) sigma_ = 7.0 / (pi * h * h);
    if constexpr (Dim == 3) sigma_ = 21.0 / (2.0 * pi * h * h * h);
    grad_scale_ = sigma_ * inv_h_ * inv_h_;
  }
  Real support() const { return h_; }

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
