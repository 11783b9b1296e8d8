// SPH_CHECK aborts with the place, the condition and the message, and costs nothing (the message
// is not even built) while its condition holds.
#include "server/engine/check.h"

#include <gtest/gtest.h>

#include <string>

namespace sph {
namespace {

TEST(CheckDeathTest, AFailedCheckNamesPlaceConditionAndMessage) {
  GTEST_FLAG_SET(death_test_style, "threadsafe");
  const int n = 3;
  EXPECT_DEATH(SPH_CHECK(n == 4, "lists for ", n, " particles, expected ", 4),
               "check_test.cc:[0-9]+: check failed: n == 4: lists for 3 particles, expected 4");
  EXPECT_DEATH(SPH_CHECK(n < 0), "check_test.cc:[0-9]+: check failed: n < 0\n");
}

TEST(Check, APassingCheckDoesNotEvaluateItsMessage) {
  int built = 0;
  const auto message = [&] {
    ++built;
    return std::string("never");
  };
  SPH_CHECK(built == 0, message());
  EXPECT_EQ(built, 0);
}

}  // namespace
}  // namespace sph
