// One simulation session: a compiled model, its running state, and the frame fan-out of its
// viewers. Transport-free: the gRPC adapters (simulation_service.h) only convert and delegate.
//
// Locking: the run (model + state) is guarded by run_mutex_, held while stepping and while
// taking a snapshot, so calls on one session are serialised. A small summary (diagnostics,
// status, times) is kept under its own mutex so Get/List never wait behind a long step.
#pragma once

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <functional>
#include <memory>
#include <mutex>
#include <string>
#include <variant>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "server/engine/compile_scene.h"
#include "server/engine/probes.h"
#include "server/engine/state.h"
#include "server/service/checkpoint.h"
#include "server/service/frame_data.h"
#include "server/service/frame_hub.h"
#include "server/service/probe_log.h"
#include "server/service/state_store.h"
#include "sph/v1/simulation_service.pb.h"

namespace sph::service {

template <int Dim>
struct Run {
  ModelPtr<Dim> model;
  State<Dim> state;
  ProbeScratch<Dim> probe_scratch;  // unused without probes
  std::vector<Real> probe_values;   // one per probe: the sample being taken
};
using AnyRun = std::variant<Run<2>, Run<3>>;

// What a restored or forked session starts from: a run to continue and its compiled model.
template <int Dim>
struct Continuation {
  ModelPtr<Dim> model;
  RestoredRun<Dim> run;
};
using AnyContinuation = std::variant<Continuation<2>, Continuation<3>>;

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

// Which probe samples a snapshot carries (FrameData::probes).
enum class SnapshotProbes {
  kNewest,          // the newest sample (GetFrame)
  kSinceLastFrame,  // those taken since the previous kSinceLastFrame snapshot (the frame stream)
};

struct AdvanceResult {
  int64_t steps = 0;
  StopReason reason = StopReason::kReached;
  double wall_seconds = 0;
};

class Session {
 public:
  // Keeps the newest `max_probe_samples` (>= 1) probe samples when the scene has probes.
  Session(std::string name, v1::Scene scene, AnyModel model, int threads,
          int64_t max_probe_samples);
  // A session that continues `start` (a restored checkpoint or a fork) instead of starting at
  // t = 0: no step-0 probe sample is taken; the probe samples and the stream's probe cursor are
  // start's (the newest max_probe_samples of them).
  Session(std::string name, v1::Scene scene, AnyContinuation start, int threads,
          int64_t max_probe_samples);

  const std::string& name() const { return name_; }
  const v1::Scene& scene() const { return scene_; }
  int64_t num_particles() const { return num_particles_; }
  int64_t estimated_bytes() const { return estimated_bytes_; }
  const v1::CompiledFacts& facts() const { return facts_; }
  FrameHub& hub() { return hub_; }

  // Takes a probe sample at step 0 and whenever the step count reaches a multiple of the
  // scene's probe_every_steps (inside advance(), so also within a long call).
  //
  // Steps until `max_steps` steps were taken, or simulated time reaches `until_time`
  // (the last step is shortened to land on it), or the run diverges, or `should_stop`
  // returns true (checked before every step). Takes the run lock.
  AdvanceResult advance(int64_t max_steps, double until_time,
                        const std::function<bool()>& should_stop);

  // Back to t = 0 (clears a divergence and the probe samples, then takes the step-0 sample).
  // Takes the run lock.
  void reset();

  // The session's complete state as a checkpoint file (checkpoint.h), written by sphd
  // `server_version`. Takes the run lock (waits for a step in progress).
  std::string checkpoint(const std::string& server_version);

  // Durability (sphd --state_dir). make_durable() keeps the session as a file in `store` (which
  // outlives it), before anyone else can see the session: save() writes it there; advance()
  // writes it after a step when `every_steps` (> 0) steps passed since the file's step, or when
  // save_if_due() asked it to. A run of failed writes logs its first failure, then at most one
  // line per `error_log_every_seconds` with the count of those not logged since.
  void make_durable(StateStore* store, int64_t every_steps, std::string server_version,
                    double error_log_every_seconds = 60);
  bool durable() const { return store_ != nullptr; }
  // The estimated size of its checkpoint file (estimate_checkpoint_bytes()), bytes.
  int64_t estimated_checkpoint_bytes() const { return checkpoint_bytes_; }
  // The session was just restored from its file of `file_bytes` bytes: its state is saved.
  void mark_saved(int64_t file_bytes);
  // Writes the file now, unless the state is the one last written or the session was deleted
  // (then OK). A failed write leaves the previous file, is logged and shows in durability().
  // Takes the run lock (waits for a call in progress).
  absl::Status save();
  // What save_now() did.
  struct SaveResult {
    bool written = false;  // false: the file already held this state
    std::string path;
    int64_t step = -1;  // the step the file holds
    double time = 0;    // its simulated time, s
    int64_t bytes = 0;  // the file's size
    double write_seconds = 0;
  };
  // Writes the file now (SaveSession) and returns once it is durable, or the state it holds
  // when that is already the current one. A call stepping the session is not interrupted: its
  // loop writes the file after its current step, and this waits for that write. FAILED_
  // PRECONDITION when the session is not durable, NOT_FOUND once it was deleted, the write's
  // error (StateStore::write) when it fails; CANCELLED or DEADLINE_EXCEEDED when `stop` says
  // so (polled while waiting for another call's loop).
  absl::StatusOr<SaveResult> save_now(const std::function<absl::Status()>& stop);
  // For the server's timer: when the state was never written, or changed and `every_seconds`
  // (> 0) of wall time passed since the last write, writes it now if no call holds the run, or
  // else asks the call's stepping loop to write it after its next step.
  void save_if_due(double every_seconds);
  // The session is deleted: removes its file; later saves do nothing.
  void forget_file();
  // How the session's file stands (unset when not durable).
  v1::Durability durability() const;
  bool last_save_failed() const;
  std::string last_save_error() const;

  // A copy of this session's complete state, probe samples and stream cursor, with its compiled
  // model (shared): a session started from it (a fork) steps on bit for bit as this one would.
  // Takes the run lock.
  AnyContinuation continuation();

  // A snapshot of the fields in `mask`, in particle id order, with the probe samples `probes`
  // asks for. Takes the run lock.
  std::shared_ptr<const FrameData> snapshot(const FieldMask& mask,
                                            SnapshotProbes probes = SnapshotProbes::kNewest);

  // The threads its steps (and its frames' surfaces) run on.
  int threads() const { return threads_; }

  // Whether the scene has probes.
  bool has_probes() const { return probe_log_ != nullptr; }
  size_t num_probes() const { return probe_log_ ? probe_log_->num_probes() : 0; }
  // Probe samples from index `since` on, at most `max_samples` (see ProbeLog::copy); returns
  // the index to continue from. Empty (no names) without probes. Never waits behind a step.
  int64_t probe_samples(int64_t since, int64_t max_samples, v1::ProbeSamples* out) const;
  // The newest probe sample (empty without probes).
  v1::ProbeSamples newest_probe_sample() const;

  // Simulated time and step now (from the summary).
  double time() const;
  int64_t current_step() const;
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
  template <int Dim>
  void init(const ModelPtr<Dim>& model, int64_t max_probe_samples);
  void refresh_summary_locked();  // run_mutex_ held
  template <bool kProbes, int Dim>
  void advance_run(Run<Dim>* run, int64_t max_steps, double until_time,
                   const std::function<bool()>& should_stop, AdvanceResult* r);
  template <int Dim>
  void take_probe_sample(Run<Dim>* run);  // run_mutex_ held
  std::string checkpoint_locked(const std::string& server_version);  // run_mutex_ held
  absl::Status save_locked();                                        // run_mutex_ held
  // What distinguishes one state of the run from another for saving: its step, the resets, and
  // a divergence (a diverging step is not committed: the step count stays).
  struct SaveKey {
    int64_t step = -1;
    int64_t resets = -1;
    bool diverged = false;
    bool operator==(const SaveKey&) const = default;
  };
  SaveKey save_key_locked() const;  // run_mutex_ held

  const std::string name_;
  const v1::Scene scene_;
  const int threads_;
  v1::CompiledFacts facts_;
  int64_t num_particles_ = 0;
  int64_t estimated_bytes_ = 0;
  std::chrono::system_clock::time_point created_;  // set once, in the constructor
  std::string parent_;  // restored or forked: the session it continues, at parent_step_
  int64_t parent_step_ = 0;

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

  // Probe samples: null without probes. Its own lock, so GetProbes never waits for a step.
  mutable std::mutex probe_mutex_;
  std::unique_ptr<ProbeLog> probe_log_;
  int64_t frame_probe_cursor_ = 0;  // the first sample the next frame of the stream carries

  std::atomic<int> busy_{0};
  FrameHub hub_;

  int64_t checkpoint_bytes_ = 0;
  // Durability: set by make_durable() before the session is shared, then constant.
  StateStore* store_ = nullptr;
  int64_t save_every_steps_ = 0;
  std::string server_version_;
  // Under run_mutex_: the run's resets, and the state last written.
  int64_t resets_ = 0;
  SaveKey saved_key_;
  std::atomic<bool> save_requested_{false};
  // save_now()'s requests: each takes a number; a write (or a finding that the file is
  // current) that began after request k was made serves every request up to k.
  std::atomic<int64_t> save_requests_{0};
  std::condition_variable save_done_;  // with durable_mutex_: saves_served_ moved on
  int64_t saves_served_ = 0;           // under durable_mutex_
  absl::Status last_save_status_;      // under durable_mutex_: of the newest write
  SaveResult last_save_;               // under durable_mutex_: what the file holds
  // Serialises this session's writes with the removal of its file.
  std::mutex file_mutex_;
  bool removed_ = false;  // under file_mutex_
  // What durability() reports.
  mutable std::mutex durable_mutex_;
  int64_t saved_step_ = -1;
  std::chrono::system_clock::time_point saved_time_;
  int64_t saved_bytes_ = 0;
  double saved_write_seconds_ = 0;
  std::string last_error_;
  std::chrono::system_clock::time_point last_error_time_;
  int64_t failed_writes_ = 0;
  // The error log's rate limit: when the last failure was logged, and the failures since.
  double error_log_every_seconds_ = 60;
  std::chrono::steady_clock::time_point error_logged_;
  int64_t errors_not_logged_ = 0;
  bool ever_attempted_ = false;
  std::chrono::steady_clock::time_point last_attempt_;
};

}  // namespace sph::service
