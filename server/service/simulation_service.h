// gRPC adapter of sph.v1.SimulationService: checks the caller, converts requests, delegates to
// the SessionManager and the Session (transport-free), and converts results back. Stepping runs
// on the StepPool's workers; the gRPC thread only waits, turning the call's cancellation and
// deadline into a stop request that takes effect before the next step.
#pragma once

#include <atomic>
#include <cstdint>
#include <string>

#include "absl/status/status.h"
#include "grpcpp/grpcpp.h"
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

 private:
  grpc::Status check_call(grpc::ServerContext* ctx) const;

  SessionManager* const sessions_;
  StepPool* const pool_;
  const ServiceOptions options_;
  std::atomic<bool> shutting_down_{false};
  std::atomic<int> calls_in_flight_{0};
  friend class CallScope;
};

}  // namespace sph::service
