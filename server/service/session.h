// One simulation session: a compiled model, its running state, and the frame fan-out of its
// viewers. Transport-free: the gRPC adapters (simulation_service.h) only convert and delegate.
//
// Locking: the run (model + state) is guarded by run_mutex_, held while stepping and while
// taking a snapshot, so calls on one session are serialised. A small summary (diagnostics,
// status, times) is kept under its own mutex so Get/List never wait behind a long step.
#pragma once

#include <atomic>
#include <chrono>
#include <cstdint>
#include <functional>
#include <memory>
#include <mutex>
#include <string>
#include <variant>

#include "absl/status/status.h"
#include "server/engine/compile_scene.h"
#include "server/engine/state.h"
#include "server/service/frame_data.h"
#include "server/service/frame_hub.h"
#include "sph/v1/simulation_service.pb.h"

namespace sph::service {

template <int Dim>
struct Run {
  ModelPtr<Dim> model;
  State<Dim> state;
};
using AnyRun = std::variant<Run<2>, Run<3>>;

// Which fields a snapshot must hold.
struct FieldMask {
  bool position = false, velocity = false, density = false, pressure = false, kind = false,
       id = false;
  bool solids = false;  // include the solid particles after the fluid ones
  FieldMask& operator|=(const FieldMask& o);
  static FieldMask of(const v1::FrameRequestOptions& options);
};

// Why advance() stopped.
enum class StopReason { kReached, kDiverged, kStopped, kStepLimit };

struct AdvanceResult {
  int64_t steps = 0;
  StopReason reason = StopReason::kReached;
  double wall_seconds = 0;
};

class Session {
 public:
  Session(std::string name, v1::Scene scene, AnyModel model, int threads);

  const std::string& name() const { return name_; }
  int64_t num_particles() const { return num_particles_; }
  int64_t estimated_bytes() const { return estimated_bytes_; }
  const v1::CompiledFacts& facts() const { return facts_; }
  FrameHub& hub() { return hub_; }

  // Steps until `max_steps` steps were taken, or simulated time reaches `until_time`
  // (the last step is shortened to land on it), or the run diverges, or `should_stop`
  // returns true (checked before every step). Takes the run lock.
  AdvanceResult advance(int64_t max_steps, double until_time,
                        const std::function<bool()>& should_stop);

  // Back to t = 0 (clears a divergence). Takes the run lock.
  void reset();

  // A snapshot of the fields in `mask`, in particle id order. Takes the run lock.
  std::shared_ptr<const FrameData> snapshot(const FieldMask& mask);

  // Simulated time and step now (from the summary).
  double time() const;
  bool diverged() const;
  v1::Diagnosis diagnosis() const;

  // The session as the API describes it.
  v1::Session describe(bool with_scene) const;

  // Seconds since the last call that used the session; `busy()` while a call is inside.
  double idle_seconds() const;
  bool busy() const { return busy_.load() > 0; }
  void touch();

  // RAII marker for a call in progress (keeps the session from expiring under it).
  class Use {
   public:
    explicit Use(Session* s) : s_(s) {
      ++s_->busy_;
      s_->touch();
    }
    ~Use() {
      s_->touch();
      --s_->busy_;
    }
    Use(const Use&) = delete;
    Use& operator=(const Use&) = delete;

   private:
    Session* s_;
  };

 private:
  void refresh_summary_locked();  // run_mutex_ held

  const std::string name_;
  const v1::Scene scene_;
  const int threads_;
  v1::CompiledFacts facts_;
  int64_t num_particles_ = 0;
  int64_t estimated_bytes_ = 0;
  const std::chrono::system_clock::time_point created_;

  std::mutex run_mutex_;
  AnyRun run_;

  mutable std::mutex summary_mutex_;
  v1::Diagnostics diagnostics_;
  v1::Diagnosis diagnosis_;
  bool diverged_ = false;
  double time_ = 0;
  double total_wall_ = 0;
  std::chrono::steady_clock::time_point last_use_;
  std::chrono::system_clock::time_point last_use_wall_;

  std::atomic<int> busy_{0};
  FrameHub hub_;
};

// Engine enums and diagnostics as the API spells them.
v1::DtReason to_proto(DtReason r);
v1::DivergenceCheck to_proto(DivergenceCheck c);
v1::Diagnostics to_proto(const Diagnostics& d);
v1::Diagnosis to_proto(const Diagnosis& d);

}  // namespace sph::service
