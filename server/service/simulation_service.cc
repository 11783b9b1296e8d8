#include "server/service/simulation_service.h"

#include <chrono>
#include <memory>
#include <optional>
#include <type_traits>

#include "absl/strings/str_format.h"
#include "server/convert/convert.h"
#include "server/service/checkpoint.h"
#include "server/service/checkpoint_chunks.h"
#include "server/service/checkpoint_upload.h"
#include "server/service/frame_encoder.h"
#include "server/service/frame_stream.h"
#include "server/service/frame_surface.h"
#include "server/service/step_session.h"
#include "spdlog/spdlog.h"

namespace sph::service {
namespace {

double ms_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}

bool constant_time_equal(const std::string& a, const std::string& b) {
  if (a.size() != b.size()) return false;
  unsigned char diff = 0;
  for (size_t i = 0; i < a.size(); ++i) diff |= static_cast<unsigned char>(a[i] ^ b[i]);
  return diff == 0;
}

// Counts a call in flight for the whole of its handler.
class CallScope {
 public:
  explicit CallScope(std::atomic<int>* calls) : calls_(calls) { ++*calls_; }
  ~CallScope() { --*calls_; }
  CallScope(const CallScope&) = delete;
  CallScope& operator=(const CallScope&) = delete;

 private:
  std::atomic<int>* calls_;
};

void log_created(const Session& s, double ms) {
  const v1::CompiledFacts& f = s.facts();
  spdlog::info(
      "{} created: {}D, {} fluid + {} solid particles, h = {} m, dt = {:.3g} s ({:.1f} ms)",
      s.name(), f.dimension(), f.num_fluid(), f.num_solid(), f.support_radius(), f.initial_dt(),
      ms);
  for (const std::string& w : f.warnings()) spdlog::warn("{}: {}", s.name(), w);
}

void log_restored(const Session& s, size_t file_bytes, double ms) {
  const v1::Session d = s.describe(false);
  spdlog::info("{} restored: {} at step {}, {} fluid + {} solid particles ({} bytes, {:.1f} ms)",
               s.name(), d.parent(), d.parent_step(), s.facts().num_fluid(), s.facts().num_solid(),
               file_bytes, ms);
}

// GetProbes' samples per reply: at most 10 bytes of step, 8 of time and 8 per value, plus field
// tags, per sample; 2 MiB of them keeps the reply well under the 4 MiB default message limit.
int64_t probe_reply_cap(size_t num_probes) {
  constexpr int64_t kReplySampleBytes = 2 << 20;
  return std::max<int64_t>(1, kReplySampleBytes / static_cast<int64_t>(20 + 9 * num_probes));
}

}  // namespace

grpc::Status to_grpc(const absl::Status& s) {
  if (s.ok()) return grpc::Status::OK;
  return grpc::Status(static_cast<grpc::StatusCode>(s.code()), std::string(s.message()));
}

SimulationServiceImpl::SimulationServiceImpl(SessionManager* sessions, StepPool* pool,
                                             ServiceOptions options)
    : sessions_(sessions), pool_(pool), options_(std::move(options)) {}

absl::Status SimulationServiceImpl::check_call(grpc::ServerContext* ctx) const {
  if (shutting_down_) return absl::UnavailableError("server shutting down");
  if (options_.auth_token.empty()) return absl::OkStatus();
  const auto& md = ctx->client_metadata();
  auto it = md.find("authorization");
  if (it == md.end()) {
    return absl::UnauthenticatedError(
        "missing bearer token: send metadata 'authorization: Bearer <token>'");
  }
  const std::string got(it->second.data(), it->second.size());
  if (!constant_time_equal(got, "Bearer " + options_.auth_token)) {
    return absl::UnauthenticatedError("wrong bearer token");
  }
  return absl::OkStatus();
}

CallSignals SimulationServiceImpl::signals(grpc::ServerContext* ctx) const {
  CallSignals call;
  call.cancelled = [ctx] { return ctx->IsCancelled(); };
  call.shutting_down = [this] { return shutting_down_.load(); };
  call.deadline = ctx->deadline();
  return call;
}

template <typename Fn>
grpc::Status SimulationServiceImpl::serve(grpc::ServerContext* ctx, Fn&& fn) {
  CallScope scope(&calls_in_flight_);
  if (absl::Status st = check_call(ctx); !st.ok()) return to_grpc(st);
  return to_grpc(fn());
}

template <typename LookFn, typename UseFn>
grpc::Status SimulationServiceImpl::with_session(grpc::ServerContext* ctx, const std::string& name,
                                                 LookFn&& look, UseFn&& use) {
  return serve(ctx, [&]() -> absl::Status {
    absl::StatusOr<std::shared_ptr<Session>> s = sessions_->get(name);
    if (!s.ok()) return s.status();
    if constexpr (!std::is_null_pointer_v<std::decay_t<LookFn>>) {
      if (absl::Status st = look(static_cast<const Session&>(**s)); !st.ok()) return st;
    }
    if constexpr (std::is_null_pointer_v<std::decay_t<UseFn>>) {
      return absl::OkStatus();
    } else {
      Session::Use in_use(s->get());
      return use(*s);
    }
  });
}

grpc::Status SimulationServiceImpl::CreateSession(grpc::ServerContext* ctx,
                                                  const v1::CreateSessionRequest* req,
                                                  v1::CreateSessionResponse* resp) {
  return serve(ctx, [&]() -> absl::Status {
    if (req->source_case() == v1::CreateSessionRequest::SOURCE_NOT_SET) {
      return absl::InvalidArgumentError("scene: required (or a checkpoint)");
    }
    const auto t0 = std::chrono::steady_clock::now();
    absl::StatusOr<std::shared_ptr<Session>> s =
        req->has_scene() ? sessions_->create(req->scene(), req->session_id())
                         : sessions_->restore(req->checkpoint(), req->session_id());
    if (!s.ok()) {
      spdlog::debug("create refused: {}", s.status().ToString());
      return s.status();
    }
    if (req->has_scene()) {
      log_created(**s, ms_since(t0));
    } else {
      log_restored(**s, req->checkpoint().size(), ms_since(t0));
    }
    *resp->mutable_session() = (*s)->describe(true);
    return absl::OkStatus();
  });
}

grpc::Status SimulationServiceImpl::GetSession(grpc::ServerContext* ctx,
                                               const v1::GetSessionRequest* req,
                                               v1::GetSessionResponse* resp) {
  // A description is no use of the session: it does not keep it from expiring.
  const auto describe = [&](const Session& s) {
    *resp->mutable_session() = s.describe(true);
    return absl::OkStatus();
  };
  return with_session(ctx, req->name(), describe, nullptr);
}

grpc::Status SimulationServiceImpl::ListSessions(grpc::ServerContext* ctx,
                                                 const v1::ListSessionsRequest*,
                                                 v1::ListSessionsResponse* resp) {
  return serve(ctx, [&] {
    for (const auto& s : sessions_->list()) *resp->add_sessions() = s->describe(false);
    return absl::OkStatus();
  });
}

grpc::Status SimulationServiceImpl::DeleteSession(grpc::ServerContext* ctx,
                                                  const v1::DeleteSessionRequest* req,
                                                  v1::DeleteSessionResponse*) {
  return serve(ctx, [&] {
    absl::Status st = sessions_->remove(req->name());
    if (st.ok()) spdlog::info("{} deleted", req->name());
    return st;
  });
}

grpc::Status SimulationServiceImpl::ResetSession(grpc::ServerContext* ctx,
                                                 const v1::ResetSessionRequest* req,
                                                 v1::ResetSessionResponse* resp) {
  return with_session(ctx, req->name(), [&](const std::shared_ptr<Session>& s) {
    s->reset();
    spdlog::info("{} reset", s->name());
    *resp->mutable_session() = s->describe(true);
    return absl::OkStatus();
  });
}

grpc::Status SimulationServiceImpl::StepSession(grpc::ServerContext* ctx,
                                                const v1::StepSessionRequest* req,
                                                v1::StepSessionResponse* resp) {
  return with_session(ctx, req->name(), [&](const std::shared_ptr<Session>& s) {
    return step_session(pool_, s, *req, sessions_->limits().max_steps_per_call, signals(ctx), resp);
  });
}

grpc::Status SimulationServiceImpl::StreamFrames(
    grpc::ServerContext* ctx, const v1::StreamFramesRequest* req,
    grpc::ServerWriter<v1::StreamFramesResponse>* writer) {
  const FrameStream stream(pool_, sessions_->limits().max_steps_per_call,
                           options_.frame_chunk_bytes, sessions_->limits().max_session_bytes);
  return with_session(
      ctx, req->name(), [&](const Session& s) { return stream.check(s, *req); },
      [&](const std::shared_ptr<Session>& s) {
        return stream.run(s, *req, signals(ctx),
                          [&](const v1::StreamFramesResponse& msg) { return writer->Write(msg); });
      });
}

grpc::Status SimulationServiceImpl::GetFrame(grpc::ServerContext* ctx,
                                             const v1::GetFrameRequest* req,
                                             grpc::ServerWriter<v1::GetFrameResponse>* writer) {
  return with_session(
      ctx, req->name(),
      [&](const Session&) { return validate_frame_options(req->frame(), "frame."); },
      [&](const std::shared_ptr<Session>& s) {
        std::shared_ptr<const FrameData> frame = s->snapshot(FieldMask::of(req->frame()));
        std::optional<FrameSurface> surface;
        if (req->frame().has_surface()) {
          absl::StatusOr<FrameSurface> got = reconstruct_frame_surface(
              *frame, req->frame().surface(), s->threads(),
              surface_budget(sessions_->limits().max_session_bytes, s->estimated_bytes()));
          if (!got.ok()) return got.status();
          surface = *std::move(got);
        }
        v1::GetFrameResponse msg;
        const bool sent = encode_frame(
            *frame, req->frame(), 0, 0, options_.frame_chunk_bytes,
            [&](v1::FrameChunk&& chunk) {
              *msg.mutable_chunk() = std::move(chunk);
              return writer->Write(msg);
            },
            surface ? &*surface : nullptr);
        return sent ? absl::OkStatus() : absl::CancelledError("client went away");
      });
}

grpc::Status SimulationServiceImpl::GetProbes(grpc::ServerContext* ctx,
                                              const v1::GetProbesRequest* req,
                                              v1::GetProbesResponse* resp) {
  const auto check = [&](const Session&) {
    if (req->since_sample() >= 0 && req->max_samples() >= 0) return absl::OkStatus();
    return absl::InvalidArgumentError(
        absl::StrFormat("since_sample, max_samples: must be >= 0, got %d and %d",
                        req->since_sample(), req->max_samples()));
  };
  return with_session(ctx, req->name(), check, [&](const std::shared_ptr<Session>& s) {
    const int64_t cap = probe_reply_cap(s->num_probes());
    const int64_t want = req->max_samples() > 0 ? std::min(req->max_samples(), cap) : cap;
    resp->set_next_sample(s->probe_samples(req->since_sample(), want, resp->mutable_samples()));
    return absl::OkStatus();
  });
}

grpc::Status SimulationServiceImpl::CheckpointSession(
    grpc::ServerContext* ctx, const v1::CheckpointSessionRequest* req,
    grpc::ServerWriter<v1::CheckpointSessionResponse>* writer) {
  return with_session(ctx, req->name(), [&](const std::shared_ptr<Session>& s) {
    return send_checkpoint(
        s.get(), options_.version, options_.frame_chunk_bytes,
        [&](const v1::CheckpointSessionResponse& msg) { return writer->Write(msg); });
  });
}

grpc::Status SimulationServiceImpl::RestoreSession(
    grpc::ServerContext* ctx, grpc::ServerReader<v1::RestoreSessionRequest>* reader,
    v1::RestoreSessionResponse* resp) {
  return serve(ctx, [&]() -> absl::Status {
    absl::StatusOr<CheckpointUpload> up = receive_checkpoint(
        sessions_, [&](v1::RestoreSessionRequest* msg) { return reader->Read(msg); }, signals(ctx));
    if (!up.ok()) return up.status();
    const auto t0 = std::chrono::steady_clock::now();
    absl::StatusOr<std::shared_ptr<Session>> s =
        sessions_->restore(up->file, up->session_id, std::move(up->reservation));
    if (!s.ok()) {
      spdlog::debug("restore refused: {}", s.status().ToString());
      return s.status();
    }
    log_restored(**s, up->file.size(), ms_since(t0));
    *resp->mutable_session() = (*s)->describe(true);
    return absl::OkStatus();
  });
}

grpc::Status SimulationServiceImpl::ForkSession(grpc::ServerContext* ctx,
                                                const v1::ForkSessionRequest* req,
                                                v1::ForkSessionResponse* resp) {
  return serve(ctx, [&]() -> absl::Status {
    const auto t0 = std::chrono::steady_clock::now();
    absl::StatusOr<std::shared_ptr<Session>> s = sessions_->fork(req->name(), req->session_id());
    if (!s.ok()) {
      spdlog::debug("fork refused: {}", s.status().ToString());
      return s.status();
    }
    const v1::Session d = (*s)->describe(true);
    spdlog::info("{} forked: {} at step {} ({:.1f} ms)", d.name(), d.parent(), d.parent_step(),
                 ms_since(t0));
    *resp->mutable_session() = d;
    return absl::OkStatus();
  });
}

grpc::Status SimulationServiceImpl::SaveSession(grpc::ServerContext* ctx,
                                                const v1::SaveSessionRequest* req,
                                                v1::SaveSessionResponse* resp) {
  const auto check = [&](const Session& s) {
    if (s.durable()) return absl::OkStatus();
    return absl::FailedPreconditionError(
        "SaveSession: this server keeps no state directory (start sphd with --state_dir DIR); "
        "CheckpointSession (sphctl checkpoint) saves a checkpoint to a file of your own");
  };
  return with_session(ctx, req->name(), check, [&](const std::shared_ptr<Session>& s) {
    const CallSignals call = signals(ctx);
    const auto stop = [&]() -> absl::Status {
      if (call.cancelled()) return absl::CancelledError("call cancelled");
      if (call.shutting_down()) {
        return absl::UnavailableError(
            "server shutting down (it writes every session before it stops)");
      }
      if (CallSignals::Clock::now() >= call.deadline) {
        return absl::DeadlineExceededError("deadline passed before the write");
      }
      return absl::OkStatus();
    };
    const auto t0 = std::chrono::steady_clock::now();
    absl::StatusOr<Session::SaveResult> r = s->save_now(stop);
    if (!r.ok()) return r.status();
    resp->set_name(s->name());
    resp->set_written(r->written);
    resp->set_path(r->path);
    resp->set_step(r->step);
    resp->set_time(r->time);
    resp->set_bytes(r->bytes);
    resp->set_write_seconds(r->written ? r->write_seconds : 0);
    spdlog::info("{} saved on request: {} at step {} ({} bytes, {:.1f} ms)", s->name(),
                 r->written ? "written" : "already on disk", r->step, r->bytes, ms_since(t0));
    return absl::OkStatus();
  });
}

grpc::Status SimulationServiceImpl::GetServerInfo(grpc::ServerContext* ctx,
                                                  const v1::GetServerInfoRequest*,
                                                  v1::GetServerInfoResponse* resp) {
  return serve(ctx, [&] {
    fill_server_info(resp);
    return absl::OkStatus();
  });
}

void SimulationServiceImpl::fill_server_info(v1::GetServerInfoResponse* resp) const {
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
  if (sessions_->durable()) {
    lim->set_max_state_bytes(l.max_state_bytes);
    *resp->mutable_state_dir() = sessions_->state_dir_status();
  }
  resp->set_sessions(sessions_->size());
  resp->set_total_particles(sessions_->total_particles());
  resp->set_total_bytes(sessions_->total_bytes());
  resp->set_auth_required(!options_.auth_token.empty());
  resp->set_checkpoint_format_version(static_cast<int32_t>(kCheckpointFormatVersion));
}

}  // namespace sph::service
