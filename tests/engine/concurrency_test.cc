// One compiled model shared by many states stepping on many threads at once, each step itself
// on several OpenMP threads: the model is read-only, so every state matches its solo run bit
// for bit (the ThreadSanitizer build runs this with OpenMP on).
#include <gtest/gtest.h>

#include <cstring>
#include <thread>
#include <vector>

#include "server/scenes/example_scenes.h"
#include "tests/support/sph_test_util.h"

namespace sph {
namespace {

TEST(EngineConcurrency, SharedModelManyStatesMatchTheSoloRun) {
  scenes::DamBreakOptions opt;
  opt.spacing = 0.08;
  opt.viscosity = LaminarViscosityParams{.kinematic_viscosity = 0.01};
  const auto model = testing::compile_or_die<2>(scenes::dam_break_2d(opt));
  constexpr int kSteps = 20;
  StepOptions o;
  o.parallel.threads = 2;
  State<2> solo = make_initial_state(*model);
  ASSERT_EQ(step_n(*model, &solo, kSteps, o), kSteps);

  std::vector<State<2>> states(2, make_initial_state(*model));
  std::vector<std::thread> threads;
  for (auto& s : states) {
    threads.emplace_back([&] { EXPECT_EQ(step_n(*model, &s, kSteps, o), kSteps); });
  }
  for (auto& t : threads) t.join();
  for (const auto& s : states) {
    ASSERT_EQ(s.num_fluid(), solo.num_fluid());
    EXPECT_EQ(s.id, solo.id);
    EXPECT_EQ(std::memcmp(s.x.data(), solo.x.data(), s.x.size() * sizeof s.x[0]), 0);
    EXPECT_EQ(std::memcmp(s.v.data(), solo.v.data(), s.v.size() * sizeof s.v[0]), 0);
  }
}

}  // namespace
}  // namespace sph
