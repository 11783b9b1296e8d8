#include "client/probe_samples.h"

#include <cstdint>

#include "absl/strings/str_cat.h"

namespace sph::client {

absl::Status check_probe_samples(const v1::ProbeSamples& p) {
  if (p.times_size() != p.steps_size()) {
    return absl::InvalidArgumentError(
        absl::StrCat("probe samples: ", p.steps_size(), " steps but ", p.times_size(), " times"));
  }
  const int64_t expected = static_cast<int64_t>(p.steps_size()) * p.names_size();
  if (p.values_size() != expected) {
    return absl::InvalidArgumentError(
        absl::StrCat("probe samples: ", p.values_size(), " values, expected ", p.steps_size(),
                     " samples x ", p.names_size(), " probes = ", expected));
  }
  return absl::OkStatus();
}

}  // namespace sph::client
