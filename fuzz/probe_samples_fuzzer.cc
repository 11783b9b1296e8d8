// Probe samples as sphctl receives them (GetProbes replies): any binary sph.v1.ProbeSamples.
// check_probe_samples must accept exactly the messages whose every sample and probe sphctl's
// table and CSV writers index (times(i), values(i * names + j)) exists, and refuse the rest.
#include <cstddef>
#include <cstdint>

#include "client/probe_samples.h"
#include "fuzz/fuzz_check.h"

FUZZ_QUIET_PROTOBUF_LOGS()

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  sph::v1::ProbeSamples p;
  if (!p.ParseFromArray(data, static_cast<int>(size))) return 0;
  const absl::Status st = sph::client::check_probe_samples(p);
  if (!st.ok()) {
    FUZZ_CHECK(st.code() == absl::StatusCode::kInvalidArgument && !st.message().empty(),
               st.ToString());
    return 0;
  }
  // The reads sphctl makes of an accepted message, each checked against the sizes (protobuf's
  // Get() does not check them in a release build).
  const int64_t k = p.names_size();
  double sum = 0;
  for (int64_t i = 0; i < p.steps_size(); ++i) {
    FUZZ_CHECK(i < p.times_size(), "times(", i, ") past ", p.times_size());
    sum += p.times(static_cast<int>(i));
    for (int64_t j = 0; j < k; ++j) {
      FUZZ_CHECK(i * k + j < p.values_size(), "values(", i * k + j, ") past ", p.values_size());
      sum += p.values(static_cast<int>(i * k + j));
    }
  }
  (void)sum;
  return 0;
}
