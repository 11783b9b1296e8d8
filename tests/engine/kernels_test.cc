// Mathematical properties of the SPH smoothing kernels (terms/term_sets.h, KernelTerms): normalisation, vanishing
// first moment, the second moment of the gradient, antisymmetry, consistency of grad_factor with
// dW/dr, compact support, positivity, monotonicity and a discrete partition of unity.
//
// Nothing here is copied from the implementation: every expected value follows from the
// definition of a smoothing kernel (integral of W is 1, W(r) depends on |r| only, and so on).

#include "server/engine/terms/term_sets.h"

#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <limits>
#include <numbers>
#include <random>
#include <string>
#include <type_traits>
#include <variant>
#include <vector>

#include "server/engine/types.h"

namespace sph {
namespace {

// Every kernel of KernelTerms (terms/term_sets.h) in 1, 2 and 3 dimensions: a kernel added to
// the list is tested here without a line of this file changing.
template <class K>
struct Case;
template <template <int> class K, int D>
struct Case<K<D>> {
  static constexpr int kDim = D;
  using Kernel = K<D>;
};

template <class D1, class D2, class D3>
struct CasesOf;
template <class... A, class... B, class... C>
struct CasesOf<std::variant<A...>, std::variant<B...>, std::variant<C...>> {
  using type = ::testing::Types<Case<A>..., Case<B>..., Case<C>...>;
};
using KernelCases = CasesOf<KernelTerms::Compiled<1>, KernelTerms::Compiled<2>,
                            KernelTerms::Compiled<3>>::type;

class CaseNames {
 public:
  template <class T>
  static std::string GetName(int) {
    return std::string(T::Kernel::Params::kName) + "_" + std::to_string(T::kDim) + "D";
  }
};

// Midpoint-lattice cells per half-width h along each axis: h/100 in 1D and 2D, h/40 in 3D.
constexpr int CellsPerH(int dim) { return dim == 3 ? 40 : 100; }

// Quadrature tolerance of the normalisation integral.
constexpr double NormTolerance(int dim) { return dim == 3 ? 3e-3 : 1e-3; }

// Moments of W and grad W over the midpoint lattice of [-h, h]^D.
template <int D>
struct Moments {
  double integral_w = 0;                                                     // int W dV
  Vec<D> integral_grad = Vec<D>::Zero();                                     // int grad W dV
  double integral_abs_grad = 0;                                              // int |grad W| dV
  Eigen::Matrix<double, D, D> x_grad = Eigen::Matrix<double, D, D>::Zero();  // int x (grad W)^T
};

template <int D, class Kernel>
Moments<D> Integrate(const Kernel& w, double h) {
  const int per = CellsPerH(D);
  const int n = 2 * per;
  const double dx = h / per;
  const double dv = std::pow(dx, D);
  Moments<D> m;
  std::array<int, D> k{};
  while (true) {
    Vec<D> x;
    for (int d = 0; d < D; ++d) x[d] = -h + (k[d] + 0.5) * dx;
    const double r = x.norm();
    const Vec<D> g = w.grad_factor(r) * x;
    m.integral_w += w.W(r) * dv;
    m.integral_grad += g * dv;
    m.integral_abs_grad += g.norm() * dv;
    m.x_grad += x * g.transpose() * dv;
    int d = 0;
    while (d < D && ++k[d] == n) k[d++] = 0;
    if (d == D) break;
  }
  return m;
}

template <class T>
class KernelTest : public ::testing::Test {};
TYPED_TEST_SUITE(KernelTest, KernelCases, CaseNames);

constexpr std::array<double, 2> kSupports = {1.0, 0.37};

TYPED_TEST(KernelTest, IntegratesToOne) {
  constexpr int D = TypeParam::kDim;
  for (const double h : kSupports) {
    const typename TypeParam::Kernel w(h);
    EXPECT_EQ(w.support(), h);
    const Moments<D> m = Integrate<D>(w, h);
    EXPECT_NEAR(m.integral_w, 1.0, NormTolerance(D)) << "h = " << h;
  }
}

TYPED_TEST(KernelTest, GradientIntegratesToZero) {
  constexpr int D = TypeParam::kDim;
  for (const double h : kSupports) {
    const typename TypeParam::Kernel w(h);
    const Moments<D> m = Integrate<D>(w, h);
    ASSERT_GT(m.integral_abs_grad, 0.5 / h) << "the gradient must not vanish identically";
    for (int d = 0; d < D; ++d) {
      EXPECT_NEAR(m.integral_grad[d], 0.0, 1e-10 * m.integral_abs_grad) << "h = " << h;
    }
  }
}

// Integration by parts: int x_a dW/dx_b dV = -delta_ab int W dV = -delta_ab. This checks the
// scale of grad_factor against the normalisation of W.
TYPED_TEST(KernelTest, GradientSecondMomentIsMinusIdentity) {
  constexpr int D = TypeParam::kDim;
  for (const double h : kSupports) {
    const typename TypeParam::Kernel w(h);
    const Moments<D> m = Integrate<D>(w, h);
    for (int a = 0; a < D; ++a) {
      for (int b = 0; b < D; ++b) {
        EXPECT_NEAR(m.x_grad(a, b), a == b ? -1.0 : 0.0, 2 * NormTolerance(D))
            << "h = " << h << ", a = " << a << ", b = " << b;
      }
    }
  }
}

TYPED_TEST(KernelTest, GradientIsExactlyAntisymmetric) {
  constexpr int D = TypeParam::kDim;
  for (const double h : kSupports) {
    const typename TypeParam::Kernel w(h);
    std::mt19937 rng(1234);
    std::uniform_real_distribution<double> u(-1.1 * h, 1.1 * h);
    int inside = 0;
    for (int s = 0; s < 2000; ++s) {
      Vec<D> r;
      for (int d = 0; d < D; ++d) r[d] = u(rng);
      const Vec<D> minus_r = -r;
      const Vec<D> g_plus = w.grad_factor(r.norm()) * r;
      const Vec<D> g_minus = w.grad_factor(minus_r.norm()) * minus_r;
      for (int d = 0; d < D; ++d) ASSERT_EQ(g_plus[d], -g_minus[d]) << "r = " << r.transpose();
      inside += r.norm() < h && g_plus.norm() > 0;
    }
    EXPECT_GT(inside, 100) << "too few samples with a non-zero gradient";
  }
}

// grad_factor(r) = (1/r) dW/dr, against a central difference of W away from the cubic spline's
// joint at q = 1/2 (where the second derivative jumps).
TYPED_TEST(KernelTest, GradFactorMatchesFiniteDifference) {
  for (const double h : kSupports) {
    const typename TypeParam::Kernel w(h);
    const double scale = w.W(0) / (h * h);  // the size of (1/r) dW/dr
    for (const double q : {0.02, 0.1, 0.2, 0.3, 0.4, 0.45, 0.56, 0.6, 0.7, 0.8, 0.9, 0.97}) {
      const double r = q * h, e = 1e-6 * h;
      const double fd = (w.W(r + e) - w.W(r - e)) / (2 * e) / r;
      EXPECT_NEAR(w.grad_factor(r), fd, 1e-6 * scale) << "h = " << h << ", q = " << q;
    }
    // At r -> 0 the factor tends to W''(0) = lim 2 (W(e) - W(0)) / e^2.
    const double e = 1e-4 * h;
    const double second = 2 * (w.W(e) - w.W(0)) / (e * e);
    EXPECT_TRUE(std::isfinite(w.grad_factor(0)));
    EXPECT_NEAR(w.grad_factor(0), second, 1e-3 * std::abs(second)) << "h = " << h;
  }
}

TYPED_TEST(KernelTest, VanishesOutsideSupport) {
  for (const double h : kSupports) {
    const typename TypeParam::Kernel w(h);
    const double inf = std::numeric_limits<double>::infinity();
    for (const double r : {h, std::nextafter(h, inf), 1.0001 * h, 1.5 * h, 2 * h, 1e3 * h}) {
      EXPECT_EQ(w.W(r), 0.0) << "h = " << h << ", r = " << r;
      EXPECT_EQ(w.grad_factor(r), 0.0) << "h = " << h << ", r = " << r;
    }
    // ... and is continuous as r reaches h from inside.
    const double just_inside = std::nextafter(h, 0.0);
    EXPECT_NEAR(w.W(just_inside), 0.0, 1e-12 * w.W(0));
    EXPECT_NEAR(w.grad_factor(just_inside), 0.0, 1e-12 * w.W(0) / (h * h));
  }
}

TYPED_TEST(KernelTest, NonNegativeNonIncreasingAndContinuous) {
  for (const double h : kSupports) {
    const typename TypeParam::Kernel w(h);
    ASSERT_GT(w.W(0), 0.0);
    const int n = 12000;
    double prev = w.W(0);
    for (int k = 1; k <= n; ++k) {
      const double r = 1.2 * h * k / n;
      const double v = w.W(r);
      ASSERT_GE(v, 0.0) << "r = " << r;
      ASSERT_LE(v, prev) << "r = " << r;
      // Lipschitz: |dW/dr| <= max |r grad_factor| <= W(0) * 4 / h for these kernels; a jump
      // would show as a step much larger than that.
      ASSERT_LE(prev - v, 4 * w.W(0) / h * (1.2 * h / n)) << "discontinuity near r = " << r;
      ASSERT_LE(w.grad_factor(r), 0.0) << "r = " << r;
      prev = v;
    }
    // Continuity across the cubic spline's joint (and anywhere else) at q = 1/2.
    const double j = 0.5 * h;
    EXPECT_NEAR(w.W(std::nextafter(j, 0.0)), w.W(std::nextafter(j, h)), 1e-12 * w.W(0));
    EXPECT_NEAR(w.grad_factor(std::nextafter(j, 0.0)), w.grad_factor(std::nextafter(j, h)),
                1e-9 * w.W(0) / (h * h));
  }
}

// W scales as h^-D: W_h(r) = h^-D W_1(r / h).
TYPED_TEST(KernelTest, ScalesWithSupport) {
  constexpr int D = TypeParam::kDim;
  const typename TypeParam::Kernel w1(1.0);
  for (const double h : {0.37, 2.5}) {
    const typename TypeParam::Kernel wh(h);
    for (const double q : {0.0, 0.1, 0.33, 0.5, 0.75, 0.99}) {
      EXPECT_NEAR(wh.W(q * h), w1.W(q) / std::pow(h, D), 1e-12 * w1.W(0) / std::pow(h, D));
      EXPECT_NEAR(wh.grad_factor(q * h), w1.grad_factor(q) / std::pow(h, D + 2),
                  1e-12 * w1.W(0) / std::pow(h, D + 2));
    }
  }
}

// Discrete partition of unity: on a square lattice of pitch dx, the sum
// sum_j dx^2 W(x_i - x_j) over the lattice is close to 1 (the lattice is a quadrature rule).
template <class Kernel>
double LatticeSum2D(double dx, double h_over_dx, const Vec<2>& xi) {
  const Kernel w(h_over_dx * dx);
  const int reach = static_cast<int>(std::ceil(h_over_dx)) + 2;
  double sum = 0;
  for (int a = -reach; a <= reach; ++a) {
    for (int b = -reach; b <= reach; ++b) {
      const Vec<2> xj(a * dx, b * dx);
      sum += dx * dx * w.W((xi - xj).norm());
    }
  }
  return sum;
}

// Query points: a lattice point, the centre of a lattice square, and a generic point.
const std::array<Vec<2>, 3> kOffsets = {Vec<2>(0, 0), Vec<2>(0.5, 0.5), Vec<2>(0.3, 0.1)};

TEST(KernelPartitionOfUnity, CubicSpline2DAtTwoSpacings) {
  for (const double dx : {1.0, 0.02, 0.37}) {
    for (const Vec<2>& o : kOffsets) {
      EXPECT_NEAR(LatticeSum2D<CubicSpline<2>>(dx, 2, dx * o), 1.0, 0.01)
          << "dx = " << dx << ", offset " << o.transpose();
    }
  }
}

// The Wendland C2 kernel is a poorer quadrature at h = 2 dx: at a lattice point the sum is
// (7 / 4 pi) (1 + 4 (1/2)^4 3 + 4 (1 - 1/sqrt 2)^4 (1 + 2 sqrt 2)) = 1.0376, so it is held to 4%
// there and to 2% at h = 3 dx.
TEST(KernelPartitionOfUnity, WendlandC2_2D) {
  const double pi = std::numbers::pi, a = 1 - 1 / std::sqrt(2.0);
  const double at_node =
      7 / (4 * pi) * (1 + 4 * 3 / 16.0 + 4 * std::pow(a, 4) * (1 + 2 * std::sqrt(2.0)));
  for (const double dx : {1.0, 0.02, 0.37}) {
    EXPECT_NEAR(LatticeSum2D<WendlandC2<2>>(dx, 2, Vec<2>::Zero()), at_node, 1e-12);
    for (const Vec<2>& o : kOffsets) {
      EXPECT_NEAR(LatticeSum2D<WendlandC2<2>>(dx, 2, dx * o), 1.0, 0.04)
          << "dx = " << dx << ", offset " << o.transpose();
      EXPECT_NEAR(LatticeSum2D<WendlandC2<2>>(dx, 3, dx * o), 1.0, 0.02)
          << "dx = " << dx << ", offset " << o.transpose();
    }
  }
}

// A finer lattice (h = 4 dx) is a better quadrature: the sum approaches 1 more closely.
TEST(KernelPartitionOfUnity, ConvergesAsLatticeRefines) {
  auto sum = [](auto w, double dx) {
    double s = 0;
    for (int a = -10; a <= 10; ++a) {
      for (int b = -10; b <= 10; ++b) s += dx * dx * w.W(dx * std::hypot(a, b));
    }
    return s;
  };
  EXPECT_NEAR(sum(CubicSpline<2>(1.0), 0.25), 1.0, 2e-3);
  EXPECT_NEAR(sum(WendlandC2<2>(1.0), 0.25), 1.0, 2e-3);
}

}  // namespace
}  // namespace sph
