#include "server/service/simulation_service.h"

#include <chrono>
#include <cmath>
#include <future>
#include <memory>

#include "absl/strings/str_format.h"
#include "server/convert/convert.h"
#include "server/service/checkpoint.h"
#include "server/service/frame_encoder.h"
#include "spdlog/spdlog.h"

namespace sph::service {
namespace {

using Clock = std::chrono::system_clock;
using std::chrono::milliseconds;

// A stop flag shared between a waiting gRPC thread and the job it waits for.
struct StopSignal {
  std::atomic<bool> stop{false};
  Clock::time_point stop_at = Clock::time_point::max();
  bool deadline_hit() const { return Clock::now() >= stop_at; }
  bool operator()() const { return stop.load() || deadline_hit(); }
};

// Stop stepping a little before the call's deadline so the reply still arrives in time.
Clock::time_point stop_time(grpc::ServerContext* ctx) {
  const Clock::time_point d = ctx->deadline();
  if (d == Clock::time_point::max()) return d;
  const auto left = d - Clock::now();
  const auto margin = std::min<Clock::duration>(milliseconds(100), left / 10);
  return d - margin;
}

grpc::Status diverged_status(const Session& s) {
  return {grpc::StatusCode::FAILED_PRECONDITION,
          "session diverged: " + s.diagnosis().message() + " (ResetSession starts it over)"};
}

double ms_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}

bool constant_time_equal(const std::string& a, const std::string& b) {
  if (a.size() != b.size()) return false;
  unsigned char diff = 0;
  for (size_t i = 0; i < a.size(); ++i) diff |= static_cast<unsigned char>(a[i] ^ b[i]);
  return diff == 0;
}

}  // namespace

// Counts a call in flight for the whole of its handler.
class CallScope {
 public:
  explicit CallScope(SimulationServiceImpl* s) : s_(s) { ++s_->calls_in_flight_; }
  ~CallScope() { --s_->calls_in_flight_; }

 private:
  SimulationServiceImpl* s_;
};

grpc::Status to_grpc(const absl::Status& s) {
  if (s.ok()) return grpc::Status::OK;
  return grpc::Status(static_cast<grpc::StatusCode>(s.code()), std::string(s.message()));
}

SimulationServiceImpl::SimulationServiceImpl(SessionManager* sessions, StepPool* pool,
                                             ServiceOptions options)
    : sessions_(sessions), pool_(pool), options_(std::move(options)) {}

grpc::Status SimulationServiceImpl::check_call(grpc::ServerContext* ctx) const {
  if (shutting_down_) return {grpc::StatusCode::UNAVAILABLE, "server shutting down"};
  if (options_.auth_token.empty()) return grpc::Status::OK;
  const auto& md = ctx->client_metadata();
  auto it = md.find("authorization");
  if (it == md.end()) {
    return {grpc::StatusCode::UNAUTHENTICATED,
            "missing bearer token: send metadata 'authorization: Bearer <token>'"};
  }
  const std::string got(it->second.data(), it->second.size());
  if (!constant_time_equal(got, "Bearer " + options_.auth_token)) {
    return {grpc::StatusCode::UNAUTHENTICATED, "wrong bearer token"};
  }
  return grpc::Status::OK;
}

grpc::Status SimulationServiceImpl::CreateSession(grpc::ServerContext* ctx,
                                                  const v1::CreateSessionRequest* req,
                                                  v1::CreateSessionResponse* resp) {
  CallScope scope(this);
  if (grpc::Status st = check_call(ctx); !st.ok()) return st;
  absl::StatusOr<std::shared_ptr<Session>> s;
  const auto t0 = std::chrono::steady_clock::now();
  switch (req->source_case()) {
    case v1::CreateSessionRequest::kScene:
      s = sessions_->create(req->scene(), req->session_id());
      break;
    case v1::CreateSessionRequest::kCheckpoint:
      s = sessions_->restore(req->checkpoint(), req->session_id());
      break;
    default:
      return {grpc::StatusCode::INVALID_ARGUMENT, "scene: required (or a checkpoint)"};
  }
  if (!s.ok()) {
    spdlog::debug("create refused: {}", s.status().ToString());
    return to_grpc(s.status());
  }
  const v1::CompiledFacts& f = (*s)->facts();
  if (req->has_scene()) {
    spdlog::info(
        "{} created: {}D, {} fluid + {} solid particles, h = {} m, dt = {:.3g} s ({:.1f} ms)",
        (*s)->name(), f.dimension(), f.num_fluid(), f.num_solid(), f.support_radius(),
        f.initial_dt(), ms_since(t0));
  } else {
    const v1::Session d = (*s)->describe(false);
    spdlog::info("{} restored: {} at step {}, {} fluid + {} solid particles ({} bytes, {:.1f} ms)",
                 (*s)->name(), d.parent(), d.parent_step(), f.num_fluid(), f.num_solid(),
                 req->checkpoint().size(), ms_since(t0));
  }
  *resp->mutable_session() = (*s)->describe(true);
  return grpc::Status::OK;
}

grpc::Status SimulationServiceImpl::GetSession(grpc::ServerContext* ctx,
                                               const v1::GetSessionRequest* req,
                                               v1::GetSessionResponse* resp) {
  CallScope scope(this);
  if (grpc::Status st = check_call(ctx); !st.ok()) return st;
  auto s = sessions_->get(req->name());
  if (!s.ok()) return to_grpc(s.status());
  *resp->mutable_session() = (*s)->describe(true);
  return grpc::Status::OK;
}

grpc::Status SimulationServiceImpl::ListSessions(grpc::ServerContext* ctx,
                                                 const v1::ListSessionsRequest*,
                                                 v1::ListSessionsResponse* resp) {
  CallScope scope(this);
  if (grpc::Status st = check_call(ctx); !st.ok()) return st;
  for (const auto& s : sessions_->list()) *resp->add_sessions() = s->describe(false);
  return grpc::Status::OK;
}

grpc::Status SimulationServiceImpl::DeleteSession(grpc::ServerContext* ctx,
                                                  const v1::DeleteSessionRequest* req,
                                                  v1::DeleteSessionResponse*) {
  CallScope scope(this);
  if (grpc::Status st = check_call(ctx); !st.ok()) return st;
  if (absl::Status st = sessions_->remove(req->name()); !st.ok()) return to_grpc(st);
  spdlog::info("{} deleted", req->name());
  return grpc::Status::OK;
}

grpc::Status SimulationServiceImpl::ResetSession(grpc::ServerContext* ctx,
                                                 const v1::ResetSessionRequest* req,
                                                 v1::ResetSessionResponse* resp) {
  CallScope scope(this);
  if (grpc::Status st = check_call(ctx); !st.ok()) return st;
  auto s = sessions_->get(req->name());
  if (!s.ok()) return to_grpc(s.status());
  Session::Use use(s->get());
  (*s)->reset();
  spdlog::info("{} reset", (*s)->name());
  *resp->mutable_session() = (*s)->describe(true);
  return grpc::Status::OK;
}

grpc::Status SimulationServiceImpl::StepSession(grpc::ServerContext* ctx,
                                                const v1::StepSessionRequest* req,
                                                v1::StepSessionResponse* resp) {
  CallScope scope(this);
  if (grpc::Status st = check_call(ctx); !st.ok()) return st;
  auto found = sessions_->get(req->name());
  if (!found.ok()) return to_grpc(found.status());
  std::shared_ptr<Session> s = *found;
  Session::Use use(s.get());
  const int64_t max_steps = sessions_->limits().max_steps_per_call;
  int64_t steps = max_steps;
  double until = INFINITY;
  switch (req->until_case()) {
    case v1::StepSessionRequest::kSteps:
      if (req->steps() <= 0 || req->steps() > max_steps) {
        return {grpc::StatusCode::INVALID_ARGUMENT,
                absl::StrFormat("steps: must be in [1, %d] (max_steps_per_call), got %d", max_steps,
                                req->steps())};
      }
      steps = req->steps();
      break;
    case v1::StepSessionRequest::kUntilTime:
      if (!std::isfinite(req->until_time()) || req->until_time() <= s->time()) {
        return {grpc::StatusCode::INVALID_ARGUMENT,
                absl::StrFormat("until_time: must be finite and after the session's time %g s, "
                                "got %g",
                                s->time(), req->until_time())};
      }
      until = req->until_time();
      break;
    default:
      return {grpc::StatusCode::INVALID_ARGUMENT, "until: give steps or until_time"};
  }
  if (s->diverged()) {
    return diverged_status(*s);
  }
  auto stop = std::make_shared<StopSignal>();
  stop->stop_at = stop_time(ctx);
  auto result = std::make_shared<AdvanceResult>();
  std::future<void> done = pool_->submit(
      [s, stop, result, steps, until] { *result = s->advance(steps, until, std::ref(*stop)); });
  while (done.wait_for(milliseconds(10)) != std::future_status::ready) {
    if (ctx->IsCancelled() || shutting_down_) stop->stop = true;
  }
  done.get();
  if (ctx->IsCancelled()) return {grpc::StatusCode::CANCELLED, "call cancelled"};
  resp->set_steps_taken(result->steps);
  const v1::Session d = s->describe(false);
  *resp->mutable_diagnostics() = d.diagnostics();
  resp->set_state(d.state());
  if (d.has_diagnosis()) *resp->mutable_diagnosis() = d.diagnosis();
  resp->set_wall_seconds(result->wall_seconds);
  resp->set_truncated(result->reason == StopReason::kStopped ||
                      result->reason == StopReason::kStepLimit);
  if (s->has_probes()) *resp->mutable_probes() = s->newest_probe_sample();
  if (result->reason == StopReason::kDiverged) {
    spdlog::warn("{} diverged: {}", s->name(), d.diagnosis().message());
  }
  if (Clock::now() >= ctx->deadline()) {
    return {grpc::StatusCode::DEADLINE_EXCEEDED, "deadline passed while stepping"};
  }
  return grpc::Status::OK;
}

grpc::Status SimulationServiceImpl::StreamFrames(
    grpc::ServerContext* ctx, const v1::StreamFramesRequest* req,
    grpc::ServerWriter<v1::StreamFramesResponse>* writer) {
  CallScope scope(this);
  if (grpc::Status st = check_call(ctx); !st.ok()) return st;
  auto found = sessions_->get(req->name());
  if (!found.ok()) return to_grpc(found.status());
  std::shared_ptr<Session> s = *found;
  if (absl::Status st = validate_frame_options(req->frame(), "frame."); !st.ok()) {
    return to_grpc(st);
  }
  const bool watch = req->watch();
  const double every_time = req->every_time();
  const int64_t every_steps = req->every_steps();
  const int64_t max_steps = sessions_->limits().max_steps_per_call;
  if (!(every_time >= 0) || !std::isfinite(every_time) || every_steps < 0) {
    return {grpc::StatusCode::INVALID_ARGUMENT, "every_time, every_steps: must be >= 0"};
  }
  if (!watch && (every_time > 0) == (every_steps > 0)) {
    return {grpc::StatusCode::INVALID_ARGUMENT,
            "every_time, every_steps: give exactly one of them > 0"};
  }
  if (every_steps > max_steps) {
    return {grpc::StatusCode::INVALID_ARGUMENT,
            absl::StrFormat("every_steps: at most %d (max_steps_per_call), got %d", max_steps,
                            every_steps)};
  }
  if (!(req->until_time() >= 0) || !std::isfinite(req->until_time()) || req->max_frames() < 0) {
    return {grpc::StatusCode::INVALID_ARGUMENT, "until_time, max_frames: must be >= 0"};
  }
  if (!watch && req->until_time() == 0 && req->max_frames() == 0) {
    return {grpc::StatusCode::INVALID_ARGUMENT, "until_time, max_frames: give at least one"};
  }
  if (!watch && req->until_time() > 0 && req->until_time() < s->time()) {
    return {grpc::StatusCode::INVALID_ARGUMENT,
            absl::StrFormat("until_time: %g s is before the session's time %g s", req->until_time(),
                            s->time())};
  }
  if (!watch && s->diverged()) {
    return diverged_status(*s);
  }
  Session::Use use(s.get());
  const bool lossless = req->delivery() != v1::DELIVERY_LATEST_ONLY;
  std::shared_ptr<Subscriber> sub = s->hub().subscribe(FieldMask::of(req->frame()), lossless);

  // The driver: advances the session frame by frame on a worker and publishes snapshots.
  auto stop = std::make_shared<StopSignal>();
  stop->stop_at = stop_time(ctx);
  auto driver_done = std::make_shared<std::atomic<bool>>(watch);
  std::future<void> driver;
  if (!watch) {
    const double until = req->until_time() > 0 ? req->until_time() : INFINITY;
    const int64_t max_frames = req->max_frames() > 0 ? req->max_frames() : INT64_MAX;
    driver = pool_->submit([s, stop, driver_done, until, max_frames, every_time, every_steps] {
      const double t0 = s->time();
      int64_t frames = 0;
      while (!(*stop)()) {
        if (!s->hub().publish(s->snapshot(s->hub().wanted(), SnapshotProbes::kSinceLastFrame),
                              std::ref(*stop))) {
          break;
        }
        ++frames;
        if (frames >= max_frames || s->diverged()) break;
        if (s->time() >= until - 1e-12 * std::max(1.0, std::abs(until))) break;
        AdvanceResult r;
        if (every_time > 0) {
          r = s->advance(INT64_MAX, std::min(until, t0 + frames * every_time), std::ref(*stop));
        } else {
          r = s->advance(every_steps, until, std::ref(*stop));
        }
        if (r.reason == StopReason::kStopped) break;
      }
      *driver_done = true;
    });
  }

  // The writer: this gRPC thread encodes and sends what reaches the mailbox.
  grpc::Status status = grpc::Status::OK;
  int64_t index = 0;
  const int64_t watch_max = watch && req->max_frames() > 0 ? req->max_frames() : INT64_MAX;
  const double watch_until = watch && req->until_time() > 0 ? req->until_time() : INFINITY;
  while (true) {
    std::optional<Subscriber::Item> item = sub->pop(milliseconds(50));
    if (!item) {
      if (ctx->IsCancelled()) {
        status = {grpc::StatusCode::CANCELLED, "call cancelled"};
        break;
      }
      if (shutting_down_) {
        status = {grpc::StatusCode::UNAVAILABLE, "server shutting down"};
        break;
      }
      if (sub->closed()) {
        status = {grpc::StatusCode::ABORTED, "session " + s->name() + " was deleted"};
        break;
      }
      if (stop->deadline_hit()) {
        status = {grpc::StatusCode::DEADLINE_EXCEEDED, "deadline reached while streaming"};
        break;
      }
      if (*driver_done && !watch) break;
      continue;
    }
    std::shared_ptr<const FrameData> frame = item->frame;
    if (!sub->wants_solids() && frame->num_particles > frame->num_fluid) {
      frame = fluid_only(*frame);
    }
    v1::StreamFramesResponse msg;
    const bool sent = encode_frame(*frame, req->frame(), index, item->missed,
                                   options_.frame_chunk_bytes, [&](v1::FrameChunk&& chunk) {
                                     *msg.mutable_chunk() = std::move(chunk);
                                     return writer->Write(msg);
                                   });
    if (!sent) {
      status = {grpc::StatusCode::CANCELLED, "client went away"};
      break;
    }
    ++index;
    if (index >= watch_max || frame->time >= watch_until) break;
  }
  stop->stop = true;
  s->hub().unsubscribe(sub);
  if (driver.valid()) driver.wait();
  if (status.ok() && s->diverged()) {
    v1::StreamFramesResponse last;
    *last.mutable_diagnosis() = s->diagnosis();
    writer->Write(last);
    spdlog::warn("{} diverged: {}", s->name(), s->diagnosis().message());
  }
  return status;
}

grpc::Status SimulationServiceImpl::GetFrame(grpc::ServerContext* ctx,
                                             const v1::GetFrameRequest* req,
                                             grpc::ServerWriter<v1::GetFrameResponse>* writer) {
  CallScope scope(this);
  if (grpc::Status st = check_call(ctx); !st.ok()) return st;
  auto found = sessions_->get(req->name());
  if (!found.ok()) return to_grpc(found.status());
  if (absl::Status st = validate_frame_options(req->frame(), "frame."); !st.ok()) {
    return to_grpc(st);
  }
  std::shared_ptr<Session> s = *found;
  Session::Use use(s.get());
  std::shared_ptr<const FrameData> frame = s->snapshot(FieldMask::of(req->frame()));
  v1::GetFrameResponse msg;
  const bool sent = encode_frame(*frame, req->frame(), 0, 0, options_.frame_chunk_bytes,
                                 [&](v1::FrameChunk&& chunk) {
                                   *msg.mutable_chunk() = std::move(chunk);
                                   return writer->Write(msg);
                                 });
  if (!sent) return {grpc::StatusCode::CANCELLED, "client went away"};
  return grpc::Status::OK;
}

grpc::Status SimulationServiceImpl::GetProbes(grpc::ServerContext* ctx,
                                              const v1::GetProbesRequest* req,
                                              v1::GetProbesResponse* resp) {
  CallScope scope(this);
  if (grpc::Status st = check_call(ctx); !st.ok()) return st;
  auto found = sessions_->get(req->name());
  if (!found.ok()) return to_grpc(found.status());
  if (req->since_sample() < 0 || req->max_samples() < 0) {
    return {grpc::StatusCode::INVALID_ARGUMENT,
            absl::StrFormat("since_sample, max_samples: must be >= 0, got %d and %d",
                            req->since_sample(), req->max_samples())};
  }
  std::shared_ptr<Session> s = *found;
  Session::Use use(s.get());
  // Per sample at most 10 bytes of step, 8 of time and 8 per value, plus field tags: a cap of
  // 2 MiB of samples keeps the reply well under the 4 MiB default message limit.
  constexpr int64_t kReplySampleBytes = 2 << 20;
  const int64_t cap =
      std::max<int64_t>(1, kReplySampleBytes / static_cast<int64_t>(20 + 9 * s->num_probes()));
  const int64_t want = req->max_samples() > 0 ? std::min(req->max_samples(), cap) : cap;
  resp->set_next_sample(s->probe_samples(req->since_sample(), want, resp->mutable_samples()));
  return grpc::Status::OK;
}

grpc::Status SimulationServiceImpl::CheckpointSession(
    grpc::ServerContext* ctx, const v1::CheckpointSessionRequest* req,
    grpc::ServerWriter<v1::CheckpointSessionResponse>* writer) {
  CallScope scope(this);
  if (grpc::Status st = check_call(ctx); !st.ok()) return st;
  auto found = sessions_->get(req->name());
  if (!found.ok()) return to_grpc(found.status());
  std::shared_ptr<Session> s = *found;
  Session::Use use(s.get());
  const auto t0 = std::chrono::steady_clock::now();
  const std::string file = s->checkpoint(options_.version);
  const double written_ms = ms_since(t0);
  auto header = read_checkpoint_header(file);
  if (!header.ok() || !*header) {
    return {grpc::StatusCode::INTERNAL, "checkpoint: the server wrote a file it cannot read"};
  }
  const int64_t total = static_cast<int64_t>(file.size());
  spdlog::info("{} checkpointed: step {}, {} bytes written in {:.1f} ms", s->name(),
               (*header)->header.step(), total, written_ms);
  v1::CheckpointSessionResponse msg;
  for (int64_t offset = 0; offset < total; offset += options_.frame_chunk_bytes) {
    msg.Clear();
    if (offset == 0) {
      msg.set_step((*header)->header.step());
      msg.set_time((*header)->header.time());
      msg.set_format_version(static_cast<int32_t>(kCheckpointFormatVersion));
    }
    msg.set_offset(offset);
    msg.set_total_bytes(total);
    msg.set_data(file.data() + offset,
                 static_cast<size_t>(std::min(options_.frame_chunk_bytes, total - offset)));
    if (!writer->Write(msg)) return {grpc::StatusCode::CANCELLED, "client went away"};
  }
  return grpc::Status::OK;
}

grpc::Status SimulationServiceImpl::RestoreSession(
    grpc::ServerContext* ctx, grpc::ServerReader<v1::RestoreSessionRequest>* reader,
    v1::RestoreSessionResponse* resp) {
  CallScope scope(this);
  if (grpc::Status st = check_call(ctx); !st.ok()) return st;
  std::string file, session_id;
  std::optional<uint64_t> expected;  // the file's length, once its header is in
  // Counts the session (and its upload) against the limits from the header on.
  std::unique_ptr<SessionManager::Reservation> reserved;
  v1::RestoreSessionRequest msg;
  for (bool first = true; reader->Read(&msg); first = false) {
    if (first) {
      session_id = msg.session_id();
    } else if (!msg.session_id().empty() && msg.session_id() != session_id) {
      return {grpc::StatusCode::INVALID_ARGUMENT, "session_id: give it in the first message only"};
    }
    file += msg.data();
    if (!expected) {
      auto header = read_checkpoint_header(file);
      if (!header.ok()) return to_grpc(header.status());
      if (*header) {
        expected = (*header)->file_bytes;
        auto reservation = sessions_->reserve_restore((*header)->header, *expected, session_id);
        if (!reservation.ok()) {
          spdlog::debug("restore refused: {}", reservation.status().ToString());
          return to_grpc(reservation.status());
        }
        reserved = *std::move(reservation);
        file.reserve(*expected);
      }
    }
    if (expected && file.size() > *expected) {
      return {grpc::StatusCode::INVALID_ARGUMENT,
              absl::StrFormat("checkpoint: bytes past the end its header announces (%d bytes)",
                              *expected)};
    }
    if (ctx->IsCancelled()) return {grpc::StatusCode::CANCELLED, "call cancelled"};
    if (shutting_down_) return {grpc::StatusCode::UNAVAILABLE, "server shutting down"};
  }
  const auto t0 = std::chrono::steady_clock::now();
  absl::StatusOr<std::shared_ptr<Session>> s =
      sessions_->restore(file, session_id, std::move(reserved));
  if (!s.ok()) {
    spdlog::debug("restore refused: {}", s.status().ToString());
    return to_grpc(s.status());
  }
  const v1::Session d = (*s)->describe(true);
  spdlog::info("{} restored: {} at step {}, {} fluid + {} solid particles ({} bytes, {:.1f} ms)",
               (*s)->name(), d.parent(), d.parent_step(), d.facts().num_fluid(),
               d.facts().num_solid(), file.size(), ms_since(t0));
  *resp->mutable_session() = d;
  return grpc::Status::OK;
}

grpc::Status SimulationServiceImpl::ForkSession(grpc::ServerContext* ctx,
                                                const v1::ForkSessionRequest* req,
                                                v1::ForkSessionResponse* resp) {
  CallScope scope(this);
  if (grpc::Status st = check_call(ctx); !st.ok()) return st;
  const auto t0 = std::chrono::steady_clock::now();
  absl::StatusOr<std::shared_ptr<Session>> s = sessions_->fork(req->name(), req->session_id());
  if (!s.ok()) {
    spdlog::debug("fork refused: {}", s.status().ToString());
    return to_grpc(s.status());
  }
  const v1::Session d = (*s)->describe(true);
  spdlog::info("{} forked: {} at step {} ({:.1f} ms)", d.name(), d.parent(), d.parent_step(),
               ms_since(t0));
  *resp->mutable_session() = d;
  return grpc::Status::OK;
}

grpc::Status SimulationServiceImpl::GetServerInfo(grpc::ServerContext* ctx,
                                                  const v1::GetServerInfoRequest*,
                                                  v1::GetServerInfoResponse* resp) {
  CallScope scope(this);
  if (grpc::Status st = check_call(ctx); !st.ok()) return st;
  resp->set_version(options_.version);
  resp->add_dimensions(2);
  resp->add_dimensions(3);
  // Capabilities from the descriptors: every choice a scene can make, every encoding and field.
  for (v1::SceneChoice& c : convert::scene_choices()) *resp->add_scene_choices() = std::move(c);
  for (const google::protobuf::EnumDescriptor* e :
       {v1::Encoding_descriptor(), v1::Field_descriptor()}) {
    for (int i = 0; i < e->value_count(); ++i) {
      const int number = e->value(i)->number();
      if (number == 0) continue;
      if (e == v1::Encoding_descriptor()) resp->add_encodings(static_cast<v1::Encoding>(number));
      if (e == v1::Field_descriptor()) resp->add_fields(static_cast<v1::Field>(number));
    }
  }
  const Limits& l = sessions_->limits();
  v1::ServerLimits* lim = resp->mutable_limits();
  lim->set_max_sessions(l.max_sessions);
  lim->set_max_particles_per_session(l.max_particles_per_session);
  lim->set_max_total_particles(l.max_total_particles);
  lim->set_max_steps_per_call(l.max_steps_per_call);
  lim->set_session_idle_timeout_seconds(l.idle_timeout_seconds);
  lim->set_frame_chunk_bytes(options_.frame_chunk_bytes);
  lim->set_core_budget(options_.core_budget);
  lim->set_threads_per_session(options_.threads_per_session);
  lim->set_max_probe_samples(l.max_probe_samples);
  lim->set_max_session_bytes(l.max_session_bytes);
  lim->set_max_total_bytes(l.max_total_bytes);
  resp->set_sessions(sessions_->size());
  resp->set_total_particles(sessions_->total_particles());
  resp->set_total_bytes(sessions_->total_bytes());
  resp->set_auth_required(!options_.auth_token.empty());
  resp->set_checkpoint_format_version(static_cast<int32_t>(kCheckpointFormatVersion));
  return grpc::Status::OK;
}

}  // namespace sph::service
