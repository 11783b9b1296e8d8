// check_probe_samples accepts the layouts the server writes and refuses those that would make
// sphctl read past an array (fuzzing found sphctl indexing unchecked GetProbes replies).
#include "client/probe_samples.h"

#include <gtest/gtest.h>

#include "absl/strings/str_cat.h"

namespace sph::client {
namespace {

v1::ProbeSamples samples(int probes, int steps) {
  v1::ProbeSamples p;
  for (int j = 0; j < probes; ++j) p.add_names(absl::StrCat("p", j));
  for (int i = 0; i < steps; ++i) {
    p.add_steps(i);
    p.add_times(0.1 * i);
    for (int j = 0; j < probes; ++j) p.add_values(i + 0.01 * j);
  }
  return p;
}

TEST(ProbeSamples, AcceptsWhatTheServerWrites) {
  EXPECT_TRUE(check_probe_samples(v1::ProbeSamples()).ok());
  EXPECT_TRUE(check_probe_samples(samples(3, 0)).ok());
  EXPECT_TRUE(check_probe_samples(samples(3, 5)).ok());
  EXPECT_TRUE(check_probe_samples(samples(0, 5)).ok());  // a session without probes
}

TEST(ProbeSamples, RefusesTooFewOrTooManyValues) {
  v1::ProbeSamples p = samples(3, 5);
  p.mutable_values()->RemoveLast();
  absl::Status st = check_probe_samples(p);
  EXPECT_EQ(st.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(st.message().find("14 values, expected 5 samples x 3 probes = 15"), std::string::npos)
      << st;
  p = samples(3, 5);
  p.add_values(1);
  EXPECT_EQ(check_probe_samples(p).code(), absl::StatusCode::kInvalidArgument);
  // Names without values: the first sample's reads would all be past the end.
  p = samples(0, 5);
  p.add_names("late");
  EXPECT_EQ(check_probe_samples(p).code(), absl::StatusCode::kInvalidArgument);
}

TEST(ProbeSamples, RefusesStepsWithoutTimes) {
  v1::ProbeSamples p = samples(2, 4);
  p.mutable_times()->RemoveLast();
  const absl::Status st = check_probe_samples(p);
  EXPECT_EQ(st.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(st.message().find("4 steps but 3 times"), std::string::npos) << st;
}

}  // namespace
}  // namespace sph::client
