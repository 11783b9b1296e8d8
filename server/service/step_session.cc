#include "server/service/step_session.h"

#include <cmath>
#include <future>

#include "absl/strings/str_format.h"
#include "spdlog/spdlog.h"

namespace sph::service {

absl::Status diverged_error(const Session& session) {
  return absl::FailedPreconditionError("session diverged: " + session.diagnosis().message() +
                                       " (ResetSession starts it over)");
}

AdvanceResult run_steps(StepPool* pool, const std::shared_ptr<Session>& session, int64_t max_steps,
                        double until_time, const CallSignals& call) {
  // The job holds its own references, so nothing it touches can end before it does.
  auto stop = std::make_shared<StopSignal>();
  stop->stop_at = call.stop_time();
  auto result = std::make_shared<AdvanceResult>();
  std::future<void> done = pool->submit([session, stop, result, max_steps, until_time] {
    *result = session->advance(max_steps, until_time, std::ref(*stop));
  });
  while (done.wait_for(std::chrono::milliseconds(10)) != std::future_status::ready) {
    if (call.cancelled() || call.shutting_down()) stop->stop = true;
  }
  done.get();
  return *result;
}

absl::Status step_session(StepPool* pool, const std::shared_ptr<Session>& session,
                          const v1::StepSessionRequest& request, int64_t max_steps_per_call,
                          const CallSignals& call, v1::StepSessionResponse* response) {
  Session& s = *session;
  int64_t steps = max_steps_per_call;
  double until = INFINITY;
  switch (request.until_case()) {
    case v1::StepSessionRequest::kSteps:
      if (request.steps() <= 0 || request.steps() > max_steps_per_call) {
        return absl::InvalidArgumentError(
            absl::StrFormat("steps: must be in [1, %d] (max_steps_per_call), got %d",
                            max_steps_per_call, request.steps()));
      }
      steps = request.steps();
      break;
    case v1::StepSessionRequest::kUntilTime:
      if (!std::isfinite(request.until_time()) || request.until_time() <= s.time()) {
        return absl::InvalidArgumentError(
            absl::StrFormat("until_time: must be finite and after the session's time %g s, got %g",
                            s.time(), request.until_time()));
      }
      until = request.until_time();
      break;
    default:
      return absl::InvalidArgumentError("until: give steps or until_time");
  }
  if (s.diverged()) return diverged_error(s);
  const AdvanceResult result = run_steps(pool, session, steps, until, call);
  if (call.cancelled()) return absl::CancelledError("call cancelled");
  response->set_steps_taken(result.steps);
  const v1::Session d = s.describe(false);
  *response->mutable_diagnostics() = d.diagnostics();
  response->set_state(d.state());
  if (d.has_diagnosis()) *response->mutable_diagnosis() = d.diagnosis();
  response->set_wall_seconds(result.wall_seconds);
  response->set_truncated(result.reason == StopReason::kStopped ||
                          result.reason == StopReason::kStepLimit);
  if (s.has_probes()) *response->mutable_probes() = s.newest_probe_sample();
  if (result.reason == StopReason::kDiverged) {
    spdlog::warn("{} diverged: {}", s.name(), d.diagnosis().message());
  }
  if (CallSignals::Clock::now() >= call.deadline) {
    return absl::DeadlineExceededError("deadline passed while stepping");
  }
  return absl::OkStatus();
}

}  // namespace sph::service
