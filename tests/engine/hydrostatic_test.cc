// A water column at rest in a tank with solid boundary particles settles to the hydrostatic
// pressure p = rho0 |g| depth (../shared/refdata/hydrostatic_tank_pysph.csv: tank 2 x 1 m, depth
// H = 0.9 m, |g| = 1 m/s^2 ramped over 1 s, c0 = 10 sqrt(g H), gamma = 1).
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <vector>

#include "server/engine/sampling.h"
#include "server/scenes/example_scenes.h"
#include "tests/support/sph_test_util.h"

namespace sph {
namespace {

// The refdata probe line x = 1.0, y = linspace(0, 0.9, 20), less the points within one support
// radius of the bottom and of the free surface, where SPH interpolation is truncated.
std::vector<Real> probe_heights(Real H, Real h) {
  std::vector<Real> ys;
  for (int k = 0; k < 20; ++k) {
    const Real y = H * k / 19.0;
    if (y >= h && y <= H - h) ys.push_back(y);
  }
  return ys;
}

// The SPH gradient sum_j V_j (f_j - f_i) grad W_ij of a linear field f = a . x, taken with the
// compiled model's kernel at a particle inside a full lattice, is exactly a for the Wendland
// kernels: compile_scene() divides their gradient by the lattice's factor
// (lattice_gradient_factor, sampling.h), without which it is 6 % off for Wendland C2 at support
// 2 dx and the water at rest balances gravity at a pressure off by as much. The cubic spline
// keeps its own gradient (its particles do not rest on the square lattice).
template <int Dim>
void expect_exact_lattice_gradient(KernelChoice kernel, Real support) {
  Scene scene = Dim == 3 ? scenes::dam_break_3d() : scenes::hydrostatic_tank_2d();
  scene.particle_spacing = 0.05;
  scene.kernel = kernel;
  scene.support_factor = support;
  auto model = testing::compile_or_die<Dim>(scene);
  const Real dx = model->spacing, V = lattice_mass(model->kernel, dx, 1);
  const int K = static_cast<int>(std::ceil(model->h / dx)) + 1;
  Vec<Dim> a;
  for (int d = 0; d < Dim; ++d) a[d] = 0.3 + d;  // any gradient
  Vec<Dim> sum = Vec<Dim>::Zero();
  std::array<int, 3> k{};
  for (k[0] = -K; k[0] <= K; ++k[0]) {
    for (k[1] = -K; k[1] <= K; ++k[1]) {
      for (k[2] = (Dim == 3 ? -K : 0); k[2] <= (Dim == 3 ? K : 0); ++k[2]) {
        Vec<Dim> xj;
        for (int d = 0; d < Dim; ++d) xj[d] = k[d] * dx;
        const Real r = xj.norm();
        // i at the origin: f_j - f_i = a . x_j, r_ij = -x_j.
        const Real F = std::visit([&](const auto& W) { return W.grad_factor(r); }, model->kernel);
        if (r > 0) sum += V * a.dot(xj) * F * (-xj);
      }
    }
  }
  const Real factor = lattice_gradient_factor(model->kernel, dx);
  if (std::holds_alternative<CubicSplineParams>(kernel)) {
    EXPECT_EQ(model->gradient_factor, 1.0);
    std::printf("%dD, cubic spline, support %g dx: gradient factor %.4f, kept\n", Dim, support,
                factor);
    return;
  }
  std::printf(
      "%dD, kernel %zu, support %g dx: gradient factor of the model's kernel %.12f "
      "(before it was divided: %.4f)\n",
      Dim, kernel.index(), support, factor, model->gradient_factor);
  EXPECT_NEAR(factor, 1.0, 1e-12);
  for (int d = 0; d < Dim; ++d) EXPECT_NEAR(sum[d], a[d], 1e-12 * a.norm()) << "axis " << d;
}

TEST(LatticeGradient, ALinearFieldsGradientIsExactOnTheLatticeForTheWendlandKernels) {
  for (Real support : {2.0, 3.0}) {
    for (KernelChoice k : {KernelChoice{CubicSplineParams{}}, KernelChoice{WendlandC2Params{}},
                           KernelChoice{WendlandC4Params{}}}) {
      expect_exact_lattice_gradient<2>(k, support);
      expect_exact_lattice_gradient<3>(k, support);
    }
  }
}

// With a kernel free of the cubic spline's pairing instability (Wendland C2) and the walls'
// pressure extrapolated from the fluid (Adami et al. 2012), the lattice is a true equilibrium:
// the column stays at rest and the floor carries rho0 g H. The cubic spline at the same
// settings leaves about 1 % of sqrt(g H) of spurious motion that starts at the walls (the
// square lattice rearranging), the mirrored wall pressure 0.3 % with Wendland C2.
TEST(Hydrostatic, WendlandC2AndExtrapolatedWallsHoldTheColumnAtRest) {
  const Real H = 0.9, g = 1.0;
  Scene scene = scenes::hydrostatic_tank_2d(0.025);  // the tank's sides whole multiples of it
  scene.kernel = WendlandC2Params{};
  scene.boundary.pressure = ExtrapolatedPressure{};
  scene.fluid.density = ContinuityDensityParams{.diffusion = 0.1};
  auto model = testing::compile_or_die<2>(scene);
  State<2> s = make_initial_state(*model);
  const StepOptions o{.parallel = {.threads = 2}};
  Real mass = 0, ke = 0, p_floor = 0;
  for (Real m : s.m) mass += m;
  const int samples = 50;
  for (int k = 1; k <= samples; ++k) {  // t in [1, 2] s, every 0.02 s
    step_until(*model, &s, 1.0 + 0.02 * k, o);
    ASSERT_FALSE(s.diverged()) << s.diagnosis.message;
    ke += s.last.kinetic_energy / samples;
    // The fluid's Shepard pressure one support radius above the floor, against its depth.
    p_floor += testing::interpolate_pressure(*model, s, Vec<2>(1.0, model->h)) /
               (model->rho0 * g * (H - model->h)) / samples;
  }
  const Real v_rms = std::sqrt(2 * ke / mass) / std::sqrt(g * H);
  std::printf(
      "Wendland C2, extrapolated walls, dx 0.025: v_rms %.3g %% of sqrt(gH), "
      "p(h) / rho0 g (H - h) %.4f\n",
      100 * v_rms, p_floor);
  EXPECT_LT(v_rms, 0.001) << "spurious speed, time mean over [1, 2] s, / sqrt(g H)";
  EXPECT_NEAR(p_floor, 1.0, 0.01) << "pressure one support radius above the floor";
}

TEST(Hydrostatic, ColumnSettlesToRhoGDepth) {
  const Real H = 0.9, g = 1.0;
  Scene scene = scenes::hydrostatic_tank_2d(0.03);
  auto model = testing::compile_or_die<2>(scene);
  State<2> s = make_initial_state(*model);
  StepOptions o;
  o.parallel.threads = 2;
  step_until(*model, &s, 2.0, o);
  ASSERT_FALSE(s.diverged()) << s.diagnosis.message;
  // Plain WCSPH keeps an undamped acoustic "breathing" of the column (period 4 H / c0 = 0.38 s);
  // the settled state is the time average, sampled every 0.02 s over t in [2, 4] s.
  const std::vector<Real> ys = probe_heights(H, model->h);
  std::vector<Real> p_mean(ys.size(), 0);
  Real mass = 0, ke = 0;
  for (Real m : s.m) mass += m;
  const int samples = 100;
  for (int k = 1; k <= samples; ++k) {
    step_until(*model, &s, 2.0 + 0.02 * k, o);
    ASSERT_FALSE(s.diverged()) << s.diagnosis.message;
    for (size_t q = 0; q < ys.size(); ++q) {
      p_mean[q] += testing::interpolate_pressure(*model, s, Vec<2>(1.0, ys[q])) / samples;
    }
    ke += s.last.kinetic_energy / samples;
  }
  const Real p_ref = model->rho0 * g * H;
  Real l1 = 0, linf = 0;
  for (size_t q = 0; q < ys.size(); ++q) {
    const Real err = std::abs(p_mean[q] - model->rho0 * g * (H - ys[q])) / p_ref;
    l1 += err / ys.size();
    linf = std::max(linf, err);
  }
  const Real bottom = p_mean[0] / (model->rho0 * g * (H - ys[0]));
  const Real v_rms = std::sqrt(2 * ke / mass);
  std::printf("hydrostatic: L1 %.4f, Linf %.4f, lowest probe ratio %.4f, v_rms %.4g m/s\n", l1,
              linf, bottom, v_rms);
  RecordProperty("l1", std::to_string(l1));
  RecordProperty("linf", std::to_string(linf));
  // Stated tolerance: the mean pressure profile within 3 % (L1) and 6 % (L-inf) of rho0 g H,
  // and at the lowest probe within 3 % of rho0 g depth.
  EXPECT_LT(l1, 0.03) << "L1 error of p(y) relative to rho0 g H";
  EXPECT_LT(linf, 0.06) << "Linf error of p(y) relative to rho0 g H";
  EXPECT_NEAR(bottom, 1.0, 0.03) << "pressure at the lowest probe";
  // The breathing stays small: rms speed under 3 % of the reference speed sqrt(g H).
  EXPECT_LT(v_rms, 0.03 * std::sqrt(g * H)) << "rms speed after settling";
  // No fluid particle went through the tank's solid walls.
  for (const auto& x : s.x) {
    ASSERT_GE(x.x(), 0.0);
    ASSERT_LE(x.x(), 2.0);
    ASSERT_GE(x.y(), 0.0);
  }
}

}  // namespace
}  // namespace sph
