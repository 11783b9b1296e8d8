// Basic numeric types of the engine.
//
// Units are SI throughout: metres, seconds, kilograms, pascals. `Dim` is the spatial dimension
// (2 or 3; the kernels also support 1 for their tests). Vectors are fixed-size Eigen vectors.
#pragma once

#include <Eigen/Core>
#include <algorithm>
#include <array>
#include <cstdint>
#include <vector>

namespace sph {

using Real = double;

template <int Dim>
using Vec = Eigen::Matrix<Real, Dim, 1>;

template <int Dim>
using IVec = Eigen::Matrix<int, Dim, 1>;

// Eigen's fixed-size vectorisable types need aligned storage; C++17 aligned new gives it to
// std::vector, so a plain std::vector is safe here.
template <int Dim>
using VecArray = std::vector<Vec<Dim>>;

using RealArray = std::vector<Real>;

// Single-precision positions by axis (structure of arrays), for the vectorised candidate test
// of the neighbour search: axis d of particle i is axis[d][i].
template <int Dim>
struct AxisArraysF {
  std::array<std::vector<float>, Dim> axis;
  std::vector<float>& operator[](int d) { return axis[d]; }
  const std::vector<float>& operator[](int d) const { return axis[d]; }
};

// x - origin in single precision by axis, with `padding` zeros after the last particle, on
// `threads` OpenMP threads. The arrays keep their capacity from call to call.
template <int Dim>
void split_axes_f(const VecArray<Dim>& x, const Eigen::Matrix<Real, Dim, 1>& origin, int padding,
                  AxisArraysF<Dim>* out, int threads = 1) {
  const int64_t n = static_cast<int64_t>(x.size());
  for (int d = 0; d < Dim; ++d) {
    (*out)[d].resize(n + padding);
    std::fill((*out)[d].begin() + n, (*out)[d].end(), 0.0f);
  }
#pragma omp parallel for num_threads(threads) schedule(static)
  for (int64_t i = 0; i < n; ++i) {
    for (int d = 0; d < Dim; ++d) (*out)[d][i] = static_cast<float>(x[i][d] - origin[d]);
  }
}

// Three components regardless of dimension: the dimension-agnostic scene uses it; in 2D the z
// component must be zero.
struct Vec3 {
  Real x = 0, y = 0, z = 0;
  Real operator[](int i) const { return i == 0 ? x : (i == 1 ? y : z); }
  Real& operator[](int i) { return i == 0 ? x : (i == 1 ? y : z); }
  bool operator==(const Vec3&) const = default;
  // Its fields for the schema visitors (schema.h).
  template <class V>
  void visit(V& v) {
    v("x", &x);
    v("y", &y);
    v("z", &z);
  }
};

template <int Dim>
Vec<Dim> to_vec(const Vec3& a) {
  Vec<Dim> r;
  for (int d = 0; d < Dim; ++d) r[d] = a[d];
  return r;
}

}  // namespace sph
