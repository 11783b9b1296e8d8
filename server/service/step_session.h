// StepSession without the transport: checks the request, steps the session on a StepPool worker
// (never on the calling thread) and waits, turning the call's cancellation, the server's
// shutdown and the call's deadline into a stop request that takes effect before the next step.
#pragma once

#include <cstdint>
#include <memory>

#include "absl/status/status.h"
#include "server/service/call_signals.h"
#include "server/service/session.h"
#include "server/service/step_pool.h"
#include "sph/v1/simulation_service.pb.h"

namespace sph::service {

// Advances `session` on a worker of `pool` as Session::advance(max_steps, until_time) does and
// waits for it, checking `call` every 10 ms: once the call is cancelled or the server shuts down,
// or the call's stop time (CallSignals::stop_time) is reached, the run stops before its next
// step (reason kStopped).
AdvanceResult run_steps(StepPool* pool, const std::shared_ptr<Session>& session, int64_t max_steps,
                        double until_time, const CallSignals& call);

// StepSession on `session`, which the caller holds in use: steps as `request` asks (run_steps)
// and fills `response` with what the steps did and the session's state after them; logs a
// divergence. Returns INVALID_ARGUMENT naming steps (in [1, max_steps_per_call]), until_time
// (finite, after the session's time) or until (neither given); FAILED_PRECONDITION for a
// session that diverged before the call (diverged_error); CANCELLED when the call was cancelled;
// DEADLINE_EXCEEDED when its deadline passed while stepping (`response` is filled all the same).
absl::Status step_session(StepPool* pool, const std::shared_ptr<Session>& session,
                          const v1::StepSessionRequest& request, int64_t max_steps_per_call,
                          const CallSignals& call, v1::StepSessionResponse* response);

// FAILED_PRECONDITION "session diverged: <diagnosis> (ResetSession starts it over)": the
// refusal of a call that would step a diverged session.
absl::Status diverged_error(const Session& session);

}  // namespace sph::service
