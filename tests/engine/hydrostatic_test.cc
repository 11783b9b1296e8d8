// A water column at rest in a tank with solid boundary particles settles to the hydrostatic
// pressure p = rho0 |g| depth (../shared/refdata/hydrostatic_tank_pysph.csv: tank 2 x 1 m, depth
// H = 0.9 m, |g| = 1 m/s^2 ramped over 1 s, c0 = 10 sqrt(g H), gamma = 1).
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <vector>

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
