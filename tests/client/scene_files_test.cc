// The example scene files in scenes/ (SPH_SCENES_DIR): every *.json parses as the proto
// JSON mapping of sph.v1.Scene, compiles, and steps without diverging; and each named scene has
// the geometry and initial state its entry in scenes/README.md promises.
#include <gtest/gtest.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <numbers>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include "server/engine/compile_scene.h"
#include "server/engine/probes.h"
#include "server/engine/state.h"
#include "server/engine/step.h"
#include "server/convert/convert.h"

#ifndef SPH_SCENES_DIR
#error "SPH_SCENES_DIR must name the scenes directory"
#endif

namespace sph {
namespace {

namespace fs = std::filesystem;

const fs::path kScenesDir{SPH_SCENES_DIR};

// The scene files scenes/README.md documents.
const std::vector<std::string> kExpectedScenes = {
    "lecture_demo",    "dam_break_2d",  "dam_break_3d", "hydrostatic_tank",
    "elliptical_drop", "taylor_green",  "poiseuille",   "drop_into_pool",
    "spheric_test2",   "wave_flume_2d", "pond_3d"};

// Steps taken by the smoke test: enough for the first pressure waves of the release or impact
// to cross a few support radii, few enough that all files together step in about a second.
const std::map<std::string, int> kSmokeSteps = {
    {"dam_break_3d", 10}, {"drop_into_pool", 50}, {"spheric_test2", 5}, {"pond_3d", 20}};
constexpr int kDefaultSmokeSteps = 100;

const StepOptions kTwoThreads{.parallel = {2}};

std::vector<std::string> scene_names_on_disk() {
  std::vector<std::string> names;
  if (!fs::is_directory(kScenesDir)) return names;
  for (const auto& entry : fs::directory_iterator(kScenesDir)) {
    if (entry.is_regular_file() && entry.path().extension() == ".json") {
      names.push_back(entry.path().stem().string());
    }
  }
  std::sort(names.begin(), names.end());
  return names;
}

std::string read_file(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream text;
  text << in.rdbuf();
  return text.str();
}

absl::StatusOr<Scene> parse_scene_file(const std::string& name) {
  const fs::path path = kScenesDir / (name + ".json");
  if (!fs::is_regular_file(path)) return absl::NotFoundError(path.string() + ": no such file");
  return convert::scene_from_json(read_file(path));
}

// The parsed scene file `name`.json; fails the test (and returns a default scene) on error.
Scene load_scene(const std::string& name) {
  absl::StatusOr<Scene> scene = parse_scene_file(name);
  EXPECT_TRUE(scene.ok()) << name << ".json: " << scene.status();
  return scene.ok() ? *scene : Scene{};
}

template <int Dim>
ModelPtr<Dim> load_model(const std::string& name) {
  absl::StatusOr<ModelPtr<Dim>> model = compile_scene_as<Dim>(load_scene(name));
  EXPECT_TRUE(model.ok()) << name << ": " << model.status();
  return model.ok() ? *model : nullptr;
}

template <int Dim>
Real kinetic_energy(const Model<Dim>& m) {
  Real ke = 0;
  for (size_t i = 0; i < m.num_fluid(); ++i) ke += 0.5 * m.m0[i] * m.v0[i].squaredNorm();
  return ke;
}

template <int Dim>
Vec<Dim> momentum(const Model<Dim>& m) {
  Vec<Dim> p = Vec<Dim>::Zero();
  for (size_t i = 0; i < m.num_fluid(); ++i) p += m.m0[i] * m.v0[i];
  return p;
}

template <int Dim>
size_t count_fluid_inside(const Model<Dim>& m, const Box& box) {
  size_t n = 0;
  for (const auto& x : m.x0) {
    bool in = true;
    for (int d = 0; d < Dim; ++d) in = in && x[d] > box.lo[d] && x[d] < box.hi[d];
    n += in;
  }
  return n;
}

TEST(SceneFiles, DirectoryHoldsTheDocumentedScenes) {
  ASSERT_TRUE(fs::is_directory(kScenesDir)) << kScenesDir;
  const std::vector<std::string> names = scene_names_on_disk();
  const std::set<std::string> on_disk(names.begin(), names.end());
  for (const std::string& name : kExpectedScenes) {
    EXPECT_TRUE(on_disk.count(name)) << name << ".json is missing from " << kScenesDir;
  }
  EXPECT_TRUE(fs::is_regular_file(kScenesDir / "README.md"));
}

// --- Every file: parse, compile, step. ---

class EverySceneFile : public ::testing::TestWithParam<std::string> {};

TEST_P(EverySceneFile, ParsesCompilesAndSteps) {
  const std::string name = GetParam();
  absl::StatusOr<Scene> scene = parse_scene_file(name);
  ASSERT_TRUE(scene.ok()) << name << ".json: " << scene.status();
  absl::StatusOr<AnyModel> model = compile_scene(*scene);
  ASSERT_TRUE(model.ok()) << name << ".json: " << model.status();
  const auto it = kSmokeSteps.find(name);
  const int steps = it != kSmokeSteps.end() ? it->second : kDefaultSmokeSteps;
  std::visit(
      [&](const auto& m) {
        auto s = make_initial_state(*m);
        const int64_t taken = step_n(*m, &s, steps, kTwoThreads);
        ASSERT_FALSE(s.diverged()) << name << ": " << s.diagnosis.message;
        EXPECT_EQ(taken, steps);
        EXPECT_GT(s.time, 0);
        EXPECT_TRUE(std::isfinite(s.last.kinetic_energy));
        // Weakly compressible: the density error stays small in the first steps.
        EXPECT_LT(s.last.max_density_error, 0.05) << name;
        for (const auto& v : s.v) ASSERT_TRUE(v.allFinite()) << name;
      },
      *model);
}

INSTANTIATE_TEST_SUITE_P(SceneFiles, EverySceneFile, ::testing::ValuesIn(scene_names_on_disk()),
                         [](const ::testing::TestParamInfo<std::string>& info) {
                           std::string id = info.param;
                           for (char& c : id) {
                             if (!std::isalnum(static_cast<unsigned char>(c))) c = '_';
                           }
                           return id;
                         });

// --- Physics facts per scene. ---

// Two blocks of 30 x 50 and 20 x 60 particles at pitch 0.1, thrown at (-5, -10) and (0, -20).
TEST(SceneFiles, LectureDemoHasTheSeedsBlocksAndMomentum) {
  auto m = load_model<2>("lecture_demo");
  ASSERT_NE(m, nullptr);
  EXPECT_EQ(m->num_fluid(), 2700u);
  EXPECT_EQ(m->num_solid(), 0u);
  EXPECT_TRUE(m->terms.reflect_walls);
  EXPECT_EQ(count_fluid_inside(*m, {{6, 2, 0}, {9, 7, 0}}), 1500u);
  EXPECT_EQ(count_fluid_inside(*m, {{3, 1, 0}, {5, 7, 0}}), 1200u);
  EXPECT_DOUBLE_EQ(m->mass_min, m->mass_max);
  const Real mass = m->mass_min;
  const Vec<2> expected = mass * (1500 * Vec<2>(-5, -10) + 1200 * Vec<2>(0, -20));
  const Vec<2> p = momentum(*m);
  EXPECT_NEAR(p.x(), expected.x(), 1e-9 * expected.norm());
  EXPECT_NEAR(p.y(), expected.y(), 1e-9 * expected.norm());
  // c0 = 200 m/s is 10 x the fastest throw.
  EXPECT_NEAR(m->c0, 200, 1e-9);
  EXPECT_NEAR(m->gravity.y(), -9.8, 1e-12);
}

// Martin & Moyce's n^2 = 2 column, 1 m x 2 m at pitch 0.02, c0 = 10 sqrt(2 g H).
TEST(SceneFiles, DamBreak2dIsAFiftyByHundredColumn) {
  auto m = load_model<2>("dam_break_2d");
  ASSERT_NE(m, nullptr);
  EXPECT_EQ(m->num_fluid(), 50u * 100u);
  EXPECT_GT(m->num_solid(), 0u);
  Real xmax = 0, ymax = 0;
  for (const auto& x : m->x0) {
    xmax = std::max(xmax, x.x());
    ymax = std::max(ymax, x.y());
  }
  EXPECT_NEAR(xmax, 0.99, 1e-9);
  EXPECT_NEAR(ymax, 1.99, 1e-9);
  EXPECT_NEAR(m->c0, 10 * std::sqrt(2 * 9.81 * 2.0), 0.01);
  EXPECT_EQ(kinetic_energy(*m), 0);
}

// The probes at t = 0 of a scene file, by name.
template <int Dim>
std::map<std::string, Real> probes_at_start(const Model<Dim>& m) {
  std::vector<Real> v(m.probes.size());
  ProbeScratch<Dim> scratch;
  evaluate_probes(m, make_initial_state(m), Parallel{}, &scratch, std::span<Real>(v));
  std::map<std::string, Real> out;
  for (size_t k = 0; k < v.size(); ++k) out[m.probes.names[k]] = v[k];
  return out;
}

// Front along +x, water height and pressure at the back wall, kinetic energy; every 10 steps.
TEST(SceneFiles, DamBreak2dProbesStartAtTheColumn) {
  auto m = load_model<2>("dam_break_2d");
  ASSERT_NE(m, nullptr);
  EXPECT_EQ(m->probes.every_steps, 10);
  std::map<std::string, Real> p = probes_at_start(*m);
  ASSERT_EQ(p.size(), 4u);
  EXPECT_NEAR(p["front"], 0.99, 1e-9) << "the column's last row";
  EXPECT_NEAR(p["height_back_wall"], 2.0, 0.01) << "the column top, within dx/2";
  EXPECT_EQ(p["kinetic_energy"], 0);
  EXPECT_GE(p["p_back_wall"], 0) << "clamped Tait: no tension";
}

// Pressure at four depths on x = 1, the fill height, the max compression; every 10 steps.
TEST(SceneFiles, HydrostaticTankProbesReadRhoGDepth) {
  auto m = load_model<2>("hydrostatic_tank");
  ASSERT_NE(m, nullptr);
  std::map<std::string, Real> p = probes_at_start(*m);
  ASSERT_EQ(p.size(), 6u);
  for (const Real y : {0.1, 0.3, 0.5, 0.7}) {
    const std::string name = "p_y" + std::to_string(y).substr(0, 3);
    ASSERT_TRUE(p.count(name)) << name;
    EXPECT_NEAR(p[name], 1000 * 1.0 * (0.9 - y), 0.04 * 1000 * (0.9 - y)) << name;
  }
  EXPECT_NEAR(p["height"], 0.9, 0.01);
  EXPECT_LT(p["max_density_error"], 0.02) << "hydrostatic: about rho0 g H / B = 1 % at the bottom";
}

// The 3D column (20 x 40 x 20) and a solid shell sampled inside the obstacle box.
TEST(SceneFiles, DamBreak3dHasColumnAndObstacle) {
  auto m = load_model<3>("dam_break_3d");
  ASSERT_NE(m, nullptr);
  EXPECT_EQ(m->num_fluid(), 20u * 40u * 20u);
  const Box obstacle{{2.4, 0, 0.35}, {2.7, 0.4, 0.65}};
  size_t in_obstacle = 0;
  for (const auto& x : m->solids.x) {
    bool in = true;
    for (int d = 0; d < 3; ++d) in = in && x[d] > obstacle.lo[d] && x[d] < obstacle.hi[d];
    in_obstacle += in;
  }
  EXPECT_GT(in_obstacle, 0u);
  EXPECT_EQ(count_fluid_inside(*m, obstacle), 0u);
}

// The MARIN tank of SPHERIC Test 2 (refdata/spheric_test2_geometry_sensors.csv): the column
// 1.228 x 1 x 0.55 m at dx = 0.025 (49 x 40 x 22, 0.24 % short along x: no warning), the box,
// the sensors on its water-facing face (dry at t = 0: NaN), H2 over a dry floor, H4 in the
// reservoir at its depth.
TEST(SceneFiles, SphericTest2IsTheMarinTank) {
  auto m = load_model<3>("spheric_test2");
  ASSERT_NE(m, nullptr);
  EXPECT_EQ(m->num_fluid(), 49u * 40u * 22u);
  EXPECT_EQ(m->warnings, std::vector<std::string>{});
  EXPECT_TRUE(m->terms.solid_pressure) << "walls of Adami et al. (2012)";
  EXPECT_TRUE(m->open_face[2][1]) << "the open roof";
  for (const auto& x : m->solids.x) ASSERT_LT(x.z(), 1.0) << "no solid above the roof's plane";
  const Box obstacle{{0.6635, 0.2985, 0}, {0.8245, 0.7015, 0.161}};
  EXPECT_EQ(count_fluid_inside(*m, obstacle), 0u);
  const CompiledProbe<3>& p1 = m->probes.probes[0];
  EXPECT_EQ(m->probes.names[0], "P1");
  EXPECT_EQ(p1.point, Vec<3>(0.8245, 0.5, 0.021));
  EXPECT_EQ(p1.axis, Vec<3>(1, 0, 0)) << "the box's water-facing face";
  std::map<std::string, Real> p = probes_at_start(*m);
  EXPECT_TRUE(std::isnan(p["P1"])) << "dry before the surge";
  EXPECT_TRUE(std::isnan(p["P3"]));
  EXPECT_EQ(p["H2"], 0.0) << "a dry floor";
  EXPECT_NEAR(p["H4"], 0.55, 0.5 * 0.025);
}

// Hydrostatic start: masses follow rho_eos(rho0 |g| depth) / rho0, so the bottom row is heavier
// than the top row by the Tait (gamma = 1) ratio (1 + g y_b / c0^2) / (1 + g y_t / c0^2).
TEST(SceneFiles, HydrostaticTankIsHeavierAtTheBottom) {
  auto m = load_model<2>("hydrostatic_tank");
  ASSERT_NE(m, nullptr);
  EXPECT_EQ(m->num_fluid(), 100u * 45u);
  Real bottom = 0, top = 0;
  for (size_t i = 0; i < m->num_fluid(); ++i) {
    if (std::abs(m->x0[i].y() - 0.01) < 1e-9) bottom = m->m0[i];
    if (std::abs(m->x0[i].y() - 0.89) < 1e-9) top = m->m0[i];
  }
  ASSERT_GT(bottom, 0);
  ASSERT_GT(top, 0);
  EXPECT_GT(bottom, top);
  const Real g = 1, c2 = m->c0 * m->c0;
  EXPECT_NEAR(bottom / top, (1 + g * 0.89 / c2) / (1 + g * 0.01 / c2), 1e-9);
  EXPECT_NEAR(m->c0, 10 * std::sqrt(g * 0.9), 1e-3);
  EXPECT_NEAR(m->gravity.norm(), 1, 1e-12);
}

// KE of u = -A x, v = A y on a disc of radius R: (1/2) rho A^2 int r^2 dA = pi rho A^2 R^4 / 4
// (= 2500 pi for rho = 1, A = 100, R = 1; Monaghan 1994's invariant).
TEST(SceneFiles, EllipticalDropStartsWithMonaghansEnergy) {
  auto m = load_model<2>("elliptical_drop");
  ASSERT_NE(m, nullptr);
  EXPECT_FALSE(m->terms.gravity);
  const Real rho = 1, A = 100, R = 1;
  const Real ke_exact = std::numbers::pi * rho * A * A * R * R * R * R / 4;
  EXPECT_NEAR(kinetic_energy(*m), ke_exact, 0.05 * ke_exact);
  // About pi R^2 / dx^2 particles on the lattice clipped to the disc.
  const Real n_area = std::numbers::pi * R * R / (0.025 * 0.025);
  EXPECT_NEAR(static_cast<Real>(m->num_fluid()), n_area, 0.02 * n_area);
  // The drop stretches to b(0.0076 s) = 1.9445 in y: the domain leaves room for it.
  EXPECT_GE(m->domain_hi.y(), 1.95 + m->h);
  EXPECT_LE(m->domain_lo.y(), -1.95 - m->h);
  // At t = 0.001 s the exact ellipse (refdata elliptical_drop_monaghan1994.csv) has b = 1.10481;
  // the outermost particles start on the circle and track it. Artificial viscosity may take a
  // little of the (exactly conserved) kinetic energy.
  auto s = make_initial_state(*m);
  step_until(*m, &s, 0.001, kTwoThreads);
  ASSERT_FALSE(s.diverged()) << s.diagnosis.message;
  Real ymax = 0;
  for (const auto& x : s.x) ymax = std::max(ymax, x.y());
  EXPECT_NEAR(ymax, 1.10481, 0.01 * 1.10481);
  EXPECT_NEAR(s.last.kinetic_energy, ke_exact, 0.03 * ke_exact);
}

// KE of the Taylor-Green field: (rho U^2 L^2 / 4) = 0.25 J/m at t = 0.
TEST(SceneFiles, TaylorGreenStartsWithAQuarterJoule) {
  auto m = load_model<2>("taylor_green");
  ASSERT_NE(m, nullptr);
  EXPECT_TRUE(m->periodic[0]);
  EXPECT_TRUE(m->periodic[1]);
  EXPECT_EQ(m->num_solid(), 0u);
  EXPECT_EQ(m->num_fluid(), 50u * 50u);
  EXPECT_NEAR(kinetic_energy(*m), 0.25, 0.03 * 0.25);
  const Vec<2> p = momentum(*m);
  EXPECT_NEAR(p.norm(), 0, 1e-9);
  Real umax = 0;
  for (const auto& v : m->v0) umax = std::max(umax, v.norm());
  EXPECT_NEAR(umax, 1, 0.01);
  // Viscous decay KE = 0.25 exp(2 b t), b = -8 pi^2 nu / L^2 (refdata taylor_green_2d_re100.csv),
  // over the first 0.1 s, before plain WCSPH's particle disorder sets in
  // (scenes/README.md).
  auto s = make_initial_state(*m);
  step_until(*m, &s, 0.1, kTwoThreads);
  ASSERT_FALSE(s.diverged()) << s.diagnosis.message;
  const Real b = -8 * std::numbers::pi * std::numbers::pi * 0.01;
  const Real ke_exact = 0.25 * std::exp(2 * b * s.time);
  EXPECT_NEAR(s.last.kinetic_energy, ke_exact, 0.05 * ke_exact);
}

// Start-up Poiseuille flow (Morris, Fox & Zhu 1997; refdata/README.md section 6), k = 2n + 1:
//   u(y, t) = F/(2 nu) y (L - y)
//             - sum_n 4 F L^2 / (nu pi^3 k^3) sin(k pi y / L) exp(-k^2 pi^2 nu t / L^2)
Real poiseuille_u(Real F, Real nu, Real L, Real y, Real t) {
  Real u = F / (2 * nu) * y * (L - y);
  const Real pi = std::numbers::pi;
  for (int n = 0; n < 200; ++n) {
    const Real k = 2 * n + 1;
    u -= 4 * F * L * L / (nu * pi * pi * pi * k * k * k) * std::sin(k * pi * y / L) *
         std::exp(-k * k * pi * pi * nu * t / (L * L));
  }
  return u;
}

// Body-force-driven channel: periodic along x, no-slip plates at y = 0 and 1. Early on the core
// accelerates freely (du/dt = F); by t = 0.5 s the profile follows the start-up series.
TEST(SceneFiles, PoiseuilleIsDrivenAlongThePeriodicAxis) {
  auto m = load_model<2>("poiseuille");
  ASSERT_NE(m, nullptr);
  EXPECT_TRUE(m->periodic[0]);
  EXPECT_FALSE(m->periodic[1]);
  EXPECT_TRUE(m->terms.solid_no_slip);
  EXPECT_EQ(m->num_fluid(), 24u * 60u);
  for (const auto& x : m->solids.x) EXPECT_TRUE(x.y() < 0 || x.y() > 1) << x.transpose();
  const Real F = m->gravity.x(), nu = std::get<LaminarViscosityParams>(m->scene.fluid.viscosity).kinematic_viscosity;
  EXPECT_GT(F, 0);
  EXPECT_EQ(m->gravity.y(), 0);
  auto centre_speed = [](const State<2>& s) {
    Real u = 0;
    int n = 0;
    for (size_t i = 0; i < s.num_fluid(); ++i) {
      if (std::abs(s.x[i].y() - 0.5) < 0.02) {
        u += s.v[i].x();
        ++n;
      }
    }
    EXPECT_GT(n, 0);
    return n > 0 ? u / n : 0;
  };
  auto s = make_initial_state(*m);
  ASSERT_EQ(step_n(*m, &s, 20, kTwoThreads), 20);
  ASSERT_FALSE(s.diverged()) << s.diagnosis.message;
  EXPECT_NEAR(centre_speed(s), F * s.time, 0.01 * F * s.time);
  step_until(*m, &s, 0.5, kTwoThreads);
  ASSERT_FALSE(s.diverged()) << s.diagnosis.message;
  const Real u_exact = poiseuille_u(F, nu, 1.0, 0.5, s.time);
  EXPECT_NEAR(centre_speed(s), u_exact, 0.05 * u_exact);
}

// A 0.5 m pool (200 x 50) at hydrostatic rest and a disc of radius 0.15 m thrown down at 2 m/s.
TEST(SceneFiles, DropIntoPoolHasPoolAndFallingDrop) {
  auto m = load_model<2>("drop_into_pool");
  ASSERT_NE(m, nullptr);
  const size_t pool = count_fluid_inside(*m, {{0, 0, 0}, {2, 0.5, 0}});
  EXPECT_EQ(pool, 200u * 50u);
  const size_t drop = m->num_fluid() - pool;
  const Real n_area = std::numbers::pi * 0.15 * 0.15 / (0.01 * 0.01);
  EXPECT_NEAR(static_cast<Real>(drop), n_area, 0.03 * n_area);
  Vec<2> p_drop = Vec<2>::Zero();
  Real m_drop = 0;
  for (size_t i = 0; i < m->num_fluid(); ++i) {
    if (m->x0[i].y() > 0.5) {
      p_drop += m->m0[i] * m->v0[i];
      m_drop += m->m0[i];
    } else {
      EXPECT_EQ(m->v0[i].norm(), 0);
    }
  }
  EXPECT_NEAR(p_drop.x(), 0, 1e-12);
  EXPECT_NEAR(p_drop.y() / m_drop, -2, 1e-12);
  // c0 is 10 x an upper bound on the impact speed, sqrt(2 g 1 m) + 2 m/s.
  EXPECT_GE(m->c0, 10 * (std::sqrt(2 * 9.81 * 1.0) + 2) - 1);
}

TEST(SceneFiles, WaveFlumeHasAPistonAtTheDeepEnd) {
  auto m = load_model<2>("wave_flume_2d");
  ASSERT_NE(m, nullptr);
  ASSERT_EQ(m->bodies.size(), 1u);
  const CompiledBody<2>& piston = m->bodies[0];
  EXPECT_FALSE(piston.dynamic);
  // A stroke of 2 x 3 cm at 0.8 Hz, its face half a spacing from the water (x = 0.295).
  EXPECT_EQ(piston.amplitude, Vec<2>(0.03, 0));
  EXPECT_NEAR(piston.angular_frequency, 2 * std::numbers::pi * 0.8, 1e-12);
  EXPECT_NEAR(piston.center0.x() + piston.half.x(), 0.295, 1e-12);
  EXPECT_EQ(count_fluid_inside(*m, {{0, 0, 0}, {0.3, 1, 0}}), 0u);
  EXPECT_EQ(m->num_fluid(), 285u * 25u);
}

TEST(SceneFiles, PondHasAFloatingDuckAndAFan) {
  auto m = load_model<3>("pond_3d");
  ASSERT_NE(m, nullptr);
  ASSERT_EQ(m->bodies.size(), 2u);
  const CompiledBody<3>& duck = m->bodies[0];
  EXPECT_TRUE(duck.dynamic);
  EXPECT_NEAR(duck.mass, 500 * 0.24 * 0.16 * 0.16, 1e-12);
  // Half as dense as water: it floats at half its height (8 cm); it starts 2 cm higher.
  EXPECT_NEAR(0.4 - (duck.center0.y() - 0.08), 0.08 - 0.02, 1e-12);
  EXPECT_FALSE(m->bodies[1].dynamic);
  EXPECT_EQ(m->bodies[1].omega, Eigen::Vector3d(0, 3, 0));
}

}  // namespace
}  // namespace sph
