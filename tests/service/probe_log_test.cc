// ProbeLog: the ring keeps the newest samples in order and counts the dropped; kept_samples()
// and restore() carry a log into another (a checkpoint), also into a smaller or larger one, and
// the restored log goes on exactly as the original.
#include "server/service/probe_log.h"

#include <gtest/gtest.h>

#include <vector>

namespace sph::service {
namespace {

void fill(ProbeLog* log, int64_t from, int64_t to) {
  for (int64_t i = from; i < to; ++i) {
    const std::vector<double> v = {static_cast<double>(i), -static_cast<double>(i)};
    log->append(10 * i, 0.5 * i, v);
  }
}

std::string all(const ProbeLog& log) {
  v1::ProbeSamples out;
  log.copy(0, 1 << 20, &out);
  return out.SerializeAsString();
}

TEST(ProbeLog, KeptSamplesAreOldestFirstAcrossTheWrap) {
  ProbeLog log({"a", "b"}, 4);
  fill(&log, 0, 7);
  const ProbeLog::Samples s = log.kept_samples();
  EXPECT_EQ(s.total, 7);
  EXPECT_EQ(s.steps, (std::vector<int64_t>{30, 40, 50, 60}));
  EXPECT_EQ(s.times, (std::vector<double>{1.5, 2, 2.5, 3}));
  EXPECT_EQ(s.values, (std::vector<double>{3, -3, 4, -4, 5, -5, 6, -6}));
}

TEST(ProbeLog, RestoredLogsGoOnAsTheOriginal) {
  for (int64_t capacity : {1, 3, 4, 5, 100}) {
    for (int64_t taken : {0, 1, 3, 4, 9}) {
      SCOPED_TRACE(testing::Message() << "capacity " << capacity << ", taken " << taken);
      ProbeLog original({"a", "b"}, 4), copy({"a", "b"}, capacity);
      fill(&original, 0, taken);
      copy.restore(original.kept_samples());
      EXPECT_EQ(copy.total(), taken);
      EXPECT_EQ(copy.first_kept(), taken - std::min<int64_t>({taken, 4, capacity}));
      // Both go on; they agree on every sample both still keep.
      fill(&original, taken, taken + 6);
      fill(&copy, taken, taken + 6);
      ProbeLog same_size({"a", "b"}, capacity);
      fill(&same_size, 0, taken + 6);
      if (capacity <= 4 || taken <= 4) {
        // Nothing the copy should keep was lost before it: it is the log it would have been.
        EXPECT_EQ(all(copy), all(same_size));
      }
      v1::ProbeSamples a, b;
      const int64_t since = std::max(original.first_kept(), copy.first_kept());
      original.copy(since, 100, &a);
      copy.copy(since, 100, &b);
      EXPECT_EQ(a.steps_size(), original.total() - since);
      a.clear_samples_dropped();  // each log counts what it dropped itself
      b.clear_samples_dropped();
      EXPECT_EQ(a.SerializeAsString(), b.SerializeAsString());
    }
  }
}

TEST(ProbeLog, ClearAfterRestoreStartsFromZero) {
  ProbeLog log({"a", "b"}, 3);
  ProbeLog::Samples s;
  s.total = 10;
  s.steps = {70, 80, 90};
  s.times = {1, 2, 3};
  s.values = {1, 2, 3, 4, 5, 6};
  log.restore(s);
  EXPECT_EQ(log.first_kept(), 7);
  log.clear();
  fill(&log, 0, 2);
  v1::ProbeSamples out;
  log.copy(0, 10, &out);
  EXPECT_EQ(out.first_sample(), 0);
  EXPECT_EQ(out.steps_size(), 2);
  EXPECT_EQ(out.steps(1), 10);
}

}  // namespace
}  // namespace sph::service
