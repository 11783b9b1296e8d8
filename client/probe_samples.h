// Client side of sph.v1.ProbeSamples (GetProbes replies, the probes of StepSession replies and
// frame headers): a check to run before anything indexes into the samples.
#pragma once

#include "absl/status/status.h"
#include "sph/v1/simulation_service.pb.h"

namespace sph::client {

// OK when the samples are laid out as the proto says: one time per step, and values holding
// steps_size() x names_size() entries (sample-major, then probe in names order), so
// times(i) and values(i * names_size() + j) exist for every sample i and probe j.
// INVALID_ARGUMENT naming the sizes otherwise (a broken or hostile reply).
absl::Status check_probe_samples(const v1::ProbeSamples& samples);

}  // namespace sph::client
