#include "server/service/frame_stream.h"

#include <algorithm>
#include <cmath>
#include <future>
#include <optional>

#include "absl/strings/str_format.h"
#include "server/service/frame_encoder.h"
#include "server/service/frame_surface.h"
#include "server/service/step_session.h"
#include "spdlog/spdlog.h"

namespace sph::service {
namespace {

using std::chrono::milliseconds;

// Publishes a snapshot, advances one interval (to the next time origin + k every_time, the origin
// being the stream's start unless given, or every_steps steps), repeats; until the stop signal,
// max_frames, until_time or a divergence.
void drive(Session* s, const StopSignal& stop, double until, int64_t max_frames, double every_time,
           int64_t every_steps, std::optional<double> time_origin,
           std::optional<int64_t> steps_origin) {
  const double t0 = time_origin.value_or(s->time());
  // The grid index of the first frame; with an origin, the session first lands on it.
  int64_t k0 = 0;
  AdvanceResult r;
  if (time_origin && every_time > 0) {
    k0 = first_frame_on_grid(t0, every_time, s->time());
    r = s->advance(INT64_MAX, std::min(until, t0 + static_cast<double>(k0) * every_time),
                   std::ref(stop));
  } else if (steps_origin && every_steps > 0) {
    const int64_t now = s->current_step();
    k0 = first_frame_on_step_grid(*steps_origin, every_steps, now);
    r = s->advance(*steps_origin + k0 * every_steps - now, until, std::ref(stop));
  }
  if (r.reason == StopReason::kStopped) return;
  int64_t frames = 0;
  while (!stop()) {
    if (!s->hub().publish(s->snapshot(s->hub().wanted(), SnapshotProbes::kSinceLastFrame),
                          std::ref(stop))) {
      break;
    }
    ++frames;
    if (frames >= max_frames || s->diverged()) break;
    if (s->time() >= until - 1e-12 * std::max(1.0, std::abs(until))) break;
    if (every_time > 0) {
      r = s->advance(INT64_MAX, std::min(until, t0 + static_cast<double>(k0 + frames) * every_time),
                     std::ref(stop));
    } else {
      r = s->advance(every_steps, until, std::ref(stop));
    }
    if (r.reason == StopReason::kStopped) break;
  }
}

}  // namespace

int64_t first_frame_on_step_grid(int64_t origin, int64_t every_steps, int64_t step) {
  return step > origin ? (step - origin + every_steps - 1) / every_steps : 0;
}

int64_t first_frame_on_grid(double origin, double every_time, double time) {
  // A time within a millionth of an interval past a grid time is on it (a step that lands on a
  // time may miss it by an ulp).
  const double k = std::ceil((time - origin) / every_time - 1e-6);
  return k > 0 ? static_cast<int64_t>(k) : 0;
}

FrameStream::FrameStream(StepPool* pool, int64_t max_steps_per_call, int64_t chunk_bytes,
                         int64_t max_session_bytes)
    : pool_(pool),
      max_steps_per_call_(max_steps_per_call),
      chunk_bytes_(chunk_bytes),
      max_session_bytes_(max_session_bytes) {}

absl::Status FrameStream::check(const Session& s, const v1::StreamFramesRequest& req) const {
  if (absl::Status st = validate_frame_options(req.frame(), "frame."); !st.ok()) return st;
  const bool watch = req.watch();
  const double every_time = req.every_time();
  const int64_t every_steps = req.every_steps();
  if (!(every_time >= 0) || !std::isfinite(every_time) || every_steps < 0) {
    return absl::InvalidArgumentError("every_time, every_steps: must be >= 0");
  }
  if (!watch && (every_time > 0) == (every_steps > 0)) {
    return absl::InvalidArgumentError("every_time, every_steps: give exactly one of them > 0");
  }
  if (every_steps > max_steps_per_call_) {
    return absl::InvalidArgumentError(absl::StrFormat(
        "every_steps: at most %d (max_steps_per_call), got %d", max_steps_per_call_, every_steps));
  }
  if (req.has_every_time_origin()) {
    const double origin = req.every_time_origin();
    if (watch || every_time <= 0) {
      return absl::InvalidArgumentError(
          "every_time_origin: only for a stream that advances the session with every_time > 0");
    }
    if (!std::isfinite(origin) || origin > s.time() + 1e-6 * every_time) {
      return absl::InvalidArgumentError(
          absl::StrFormat("every_time_origin: must be finite and at most the session's time %g "
                          "s, got %g",
                          s.time(), origin));
    }
  }
  if (req.has_every_steps_origin()) {
    if (watch || every_steps <= 0) {
      return absl::InvalidArgumentError(
          "every_steps_origin: only for a stream that advances the session with every_steps > 0");
    }
    if (req.every_steps_origin() < 0 || req.every_steps_origin() > s.current_step()) {
      return absl::InvalidArgumentError(
          absl::StrFormat("every_steps_origin: must be in [0, the session's step %d], got %d",
                          s.current_step(), req.every_steps_origin()));
    }
  }
  if (!(req.until_time() >= 0) || !std::isfinite(req.until_time()) || req.max_frames() < 0) {
    return absl::InvalidArgumentError("until_time, max_frames: must be >= 0");
  }
  if (!watch && req.until_time() == 0 && req.max_frames() == 0) {
    return absl::InvalidArgumentError("until_time, max_frames: give at least one");
  }
  if (!watch && req.until_time() > 0 && req.until_time() < s.time()) {
    return absl::InvalidArgumentError(absl::StrFormat(
        "until_time: %g s is before the session's time %g s", req.until_time(), s.time()));
  }
  if (!watch && s.diverged()) return diverged_error(s);
  return absl::OkStatus();
}

absl::Status FrameStream::run(const std::shared_ptr<Session>& session,
                              const v1::StreamFramesRequest& req, const CallSignals& call,
                              const Sink& sink) const {
  Session& s = *session;
  const bool watch = req.watch();
  const bool lossless = req.delivery() != v1::DELIVERY_LATEST_ONLY;
  std::shared_ptr<Subscriber> sub = s.hub().subscribe(FieldMask::of(req.frame()), lossless);

  auto stop = std::make_shared<StopSignal>();
  stop->stop_at = call.stop_time();
  auto driver_done = std::make_shared<std::atomic<bool>>(watch);
  std::future<void> driver;
  if (!watch) {
    const double until = req.until_time() > 0 ? req.until_time() : INFINITY;
    const int64_t max_frames = req.max_frames() > 0 ? req.max_frames() : INT64_MAX;
    const std::optional<double> time_origin =
        req.has_every_time_origin() ? std::optional<double>(req.every_time_origin()) : std::nullopt;
    const std::optional<int64_t> steps_origin =
        req.has_every_steps_origin() ? std::optional<int64_t>(req.every_steps_origin())
                                     : std::nullopt;
    driver =
        pool_->submit([session, stop, driver_done, until, max_frames, time_origin, steps_origin,
                       every_time = req.every_time(), every_steps = req.every_steps()] {
          drive(session.get(), *stop, until, max_frames, every_time, every_steps, time_origin,
                steps_origin);
          *driver_done = true;
        });
  }

  // The writer: sends what reaches the mailbox; between frames, looks for a reason to end.
  absl::Status status;
  int64_t index = 0;
  const int64_t watch_max = watch && req.max_frames() > 0 ? req.max_frames() : INT64_MAX;
  const double watch_until = watch && req.until_time() > 0 ? req.until_time() : INFINITY;
  v1::StreamFramesResponse msg;
  while (true) {
    std::optional<Subscriber::Item> item = sub->pop(milliseconds(50));
    if (!item) {
      if (call.cancelled()) {
        status = absl::CancelledError("call cancelled");
        break;
      }
      if (call.shutting_down()) {
        status = absl::UnavailableError("server shutting down");
        break;
      }
      if (sub->closed()) {
        status = absl::AbortedError("session " + s.name() + " was deleted");
        break;
      }
      if (stop->deadline_hit()) {
        status = absl::DeadlineExceededError("deadline reached while streaming");
        break;
      }
      if (*driver_done && !watch) break;
      continue;
    }
    std::shared_ptr<const FrameData> frame = item->frame;
    if (!sub->wants_solids() && frame->num_particles > frame->num_fluid) {
      frame = fluid_only(*frame);
    }
    // The surface is meshed here, on the writer's thread, while the driver steps on.
    std::optional<FrameSurface> surface;
    if (req.frame().has_surface()) {
      absl::StatusOr<FrameSurface> got =
          reconstruct_frame_surface(*frame, req.frame().surface(), s.threads(),
                                    surface_budget(max_session_bytes_, s.estimated_bytes()));
      if (!got.ok()) {
        status = got.status();
        break;
      }
      surface = *std::move(got);
    }
    const bool sent = encode_frame(
        *frame, req.frame(), index, item->missed, chunk_bytes_,
        [&](v1::FrameChunk&& chunk) {
          *msg.mutable_chunk() = std::move(chunk);
          return sink(msg);
        },
        surface ? &*surface : nullptr);
    if (!sent) {
      status = absl::CancelledError("client went away");
      break;
    }
    ++index;
    if (index >= watch_max || frame->time >= watch_until) break;
  }
  stop->stop = true;
  s.hub().unsubscribe(sub);
  if (driver.valid()) driver.wait();
  if (status.ok() && s.diverged()) {
    v1::StreamFramesResponse last;
    *last.mutable_diagnosis() = s.diagnosis();
    sink(last);
    spdlog::warn("{} diverged: {}", s.name(), s.diagnosis().message());
  }
  return status;
}

}  // namespace sph::service
