// gRPC adapter of sph.v1.SimulationService: checks the caller, finds the session, and delegates
// to transport-free functions (the SessionManager, the Session, step_session.h, frame_stream.h,
// checkpoint_chunks.h, checkpoint_upload.h), handing them the call as CallSignals and the
// writer or reader as a function; their absl::Status becomes the call's.
#pragma once

#include <atomic>
#include <cstdint>
#include <string>
#include <utility>

#include "absl/status/status.h"
#include "grpcpp/grpcpp.h"
#include "server/service/call_signals.h"
#include "server/service/session_manager.h"
#include "server/service/step_pool.h"
#include "sph/v1/simulation_service.grpc.pb.h"

namespace sph::service {

struct ServiceOptions {
  std::string version = "0.1.0";
  int64_t frame_chunk_bytes = 1 << 20;  // payload bytes per FrameChunk, <= 1 MiB
  std::string auth_token;               // empty: no authentication
  int core_budget = 1;
  int threads_per_session = 1;
};

// absl and gRPC share the canonical status codes.
grpc::Status to_grpc(const absl::Status& s);

class SimulationServiceImpl final : public v1::SimulationService::Service {
 public:
  SimulationServiceImpl(SessionManager* sessions, StepPool* pool, ServiceOptions options);

  // Open streams end with UNAVAILABLE and new calls are refused; for a graceful shutdown.
  void begin_shutdown() { shutting_down_ = true; }
  // Calls of this service now running.
  int calls_in_flight() const { return calls_in_flight_.load(); }

  grpc::Status CreateSession(grpc::ServerContext* ctx, const v1::CreateSessionRequest* req,
                             v1::CreateSessionResponse* resp) override;
  grpc::Status GetSession(grpc::ServerContext* ctx, const v1::GetSessionRequest* req,
                          v1::GetSessionResponse* resp) override;
  grpc::Status ListSessions(grpc::ServerContext* ctx, const v1::ListSessionsRequest* req,
                            v1::ListSessionsResponse* resp) override;
  grpc::Status DeleteSession(grpc::ServerContext* ctx, const v1::DeleteSessionRequest* req,
                             v1::DeleteSessionResponse* resp) override;
  grpc::Status ResetSession(grpc::ServerContext* ctx, const v1::ResetSessionRequest* req,
                            v1::ResetSessionResponse* resp) override;
  grpc::Status StepSession(grpc::ServerContext* ctx, const v1::StepSessionRequest* req,
                           v1::StepSessionResponse* resp) override;
  grpc::Status StreamFrames(grpc::ServerContext* ctx, const v1::StreamFramesRequest* req,
                            grpc::ServerWriter<v1::StreamFramesResponse>* writer) override;
  grpc::Status GetFrame(grpc::ServerContext* ctx, const v1::GetFrameRequest* req,
                        grpc::ServerWriter<v1::GetFrameResponse>* writer) override;
  // Probe samples from since_sample on, at most max_samples and at most about 2 MiB of them per
  // reply (next_sample continues). NOT_FOUND for an unknown session, INVALID_ARGUMENT for a
  // negative since_sample or max_samples. A session without probes gives an empty reply.
  grpc::Status GetProbes(grpc::ServerContext* ctx, const v1::GetProbesRequest* req,
                         v1::GetProbesResponse* resp) override;
  grpc::Status GetServerInfo(grpc::ServerContext* ctx, const v1::GetServerInfoRequest* req,
                             v1::GetServerInfoResponse* resp) override;
  // The checkpoint file in pieces of at most frame_chunk_bytes. NOT_FOUND for an unknown session.
  grpc::Status CheckpointSession(
      grpc::ServerContext* ctx, const v1::CheckpointSessionRequest* req,
      grpc::ServerWriter<v1::CheckpointSessionResponse>* writer) override;
  // Collects the file's pieces; judges the limits from its header as soon as that has arrived,
  // so an oversized checkpoint is refused before the rest of it is sent.
  grpc::Status RestoreSession(grpc::ServerContext* ctx,
                              grpc::ServerReader<v1::RestoreSessionRequest>* reader,
                              v1::RestoreSessionResponse* resp) override;
  grpc::Status ForkSession(grpc::ServerContext* ctx, const v1::ForkSessionRequest* req,
                           v1::ForkSessionResponse* resp) override;
  // The session's file in the state directory written now (Session::save_now).
  // FAILED_PRECONDITION without a state directory.
  grpc::Status SaveSession(grpc::ServerContext* ctx, const v1::SaveSessionRequest* req,
                           v1::SaveSessionResponse* resp) override;

 private:
  // Runs `fn` (returning absl::Status) as one call: counted in flight, refused while shutting
  // down or without the bearer token; its status becomes the call's.
  template <typename Fn>
  grpc::Status serve(grpc::ServerContext* ctx, Fn&& fn);
  // A call on session `name`, through serve(): finds the session, runs `look(const Session&)`,
  // which reads it without using it (a request refused there, or a description, does not keep
  // the session from expiring), then, if that gave OK, `use(const std::shared_ptr<Session>&)`
  // under a Session::Use. Either may be nullptr (skipped).
  template <typename LookFn, typename UseFn>
  grpc::Status with_session(grpc::ServerContext* ctx, const std::string& name, LookFn&& look,
                            UseFn&& use);
  template <typename UseFn>
  grpc::Status with_session(grpc::ServerContext* ctx, const std::string& name, UseFn&& use) {
    return with_session(ctx, name, nullptr, std::forward<UseFn>(use));
  }
  absl::Status check_call(grpc::ServerContext* ctx) const;
  // The call as the transport-free handlers see it.
  CallSignals signals(grpc::ServerContext* ctx) const;
  void fill_server_info(v1::GetServerInfoResponse* resp) const;

  SessionManager* const sessions_;
  StepPool* const pool_;
  const ServiceOptions options_;
  std::atomic<bool> shutting_down_{false};
  std::atomic<int> calls_in_flight_{0};
};

}  // namespace sph::service
