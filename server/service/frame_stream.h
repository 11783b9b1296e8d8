// StreamFrames without the transport.
//
// A driving stream advances its session frame by frame on a StepPool worker (the driver) and
// publishes a snapshot to the session's FrameHub before each interval of steps or of simulated
// time; a watching stream (request.watch) only reads what another stream's driver publishes.
// Either way the calling thread is the writer: it pops its own subscriber's mailbox, encodes each
// frame (frame_encoder.h) and hands the messages to a sink.
#pragma once

#include <cstdint>
#include <functional>
#include <memory>

#include "absl/status/status.h"
#include "server/service/call_signals.h"
#include "server/service/session.h"
#include "server/service/step_pool.h"
#include "sph/v1/simulation_service.pb.h"

namespace sph::service {

// The index k of the first frame time origin + k every_time at or after `time` (a time within
// 1e-6 intervals past a frame time counts as on it), 0 when `time` is before `origin`.
// sphctl's --resume numbers its files the same way.
int64_t first_frame_on_grid(double origin, double every_time, double time);
// The same for steps: the first k with origin + k every_steps >= step.
int64_t first_frame_on_step_grid(int64_t origin, int64_t every_steps, int64_t step);

class FrameStream {
 public:
  // Sends one message of the stream (a frame's chunk, or the final diagnosis); false once the
  // client is gone.
  using Sink = std::function<bool(const v1::StreamFramesResponse&)>;

  // Drivers run on `pool`; every_steps may be at most `max_steps_per_call`; each FrameChunk
  // carries at most `chunk_bytes` (>= 1024) payload bytes; a frame's surface may take what
  // `max_session_bytes` leaves beside the session's estimate (reconstruct_frame_surface).
  FrameStream(StepPool* pool, int64_t max_steps_per_call, int64_t chunk_bytes,
              int64_t max_session_bytes = INT64_MAX);

  // Whether `request` may stream `session` now. INVALID_ARGUMENT naming the field: frame.* (as
  // validate_frame_options), every_time / every_steps (>= 0; exactly one of them > 0 unless
  // watching; every_steps at most max_steps_per_call), until_time / max_frames (>= 0; at least
  // one given unless watching; until_time not before the session's time), every_time_origin
  // (finite, at most the session's time, only with every_time when not watching),
  // every_steps_origin (in [0, the session's step], only with every_steps);
  // FAILED_PRECONDITION for a diverged session unless watching (diverged_error).
  absl::Status check(const Session& session, const v1::StreamFramesRequest& request) const;

  // Streams `session` as `request` asks; the request passed check() and the caller holds the
  // session in use. Frames go to `sink` until max_frames were sent or until_time was reached (a
  // driver also ends when the session diverges), then OK, after one last message with the
  // diagnosis if the session diverged (logged). Otherwise ends with CANCELLED "call cancelled"
  // (call.cancelled()) or "client went away" (the sink refused a message), UNAVAILABLE "server
  // shutting down", ABORTED "session <name> was deleted" (its streams were closed), or
  // DEADLINE_EXCEEDED at the call's stop time. The driver has finished when run() returns.
  absl::Status run(const std::shared_ptr<Session>& session, const v1::StreamFramesRequest& request,
                   const CallSignals& call, const Sink& sink) const;

 private:
  StepPool* const pool_;
  const int64_t max_steps_per_call_;
  const int64_t chunk_bytes_;
  const int64_t max_session_bytes_;
};

}  // namespace sph::service
