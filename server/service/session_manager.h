// The server's sessions: creation (from a scene, a checkpoint or another session) against the
// limits, look-up by name, expiry.
#pragma once

#include <cstdint>
#include <map>
#include <memory>
#include <mutex>
#include <random>
#include <string>
#include <string_view>
#include <vector>

#include "absl/status/statusor.h"
#include "server/engine/compile_scene.h"
#include "server/service/session.h"
#include "server/service/state_store.h"
#include "sph/v1/checkpoint.pb.h"
#include "sph/v1/simulation_service.pb.h"

namespace sph::service {

struct Limits {
  int max_sessions = 64;
  int64_t max_particles_per_session = 2'000'000;
  int64_t max_total_particles = 8'000'000;
  int64_t max_steps_per_call = 1'000'000;
  double idle_timeout_seconds = 3600;   // 0 = never expire
  int64_t max_probe_samples = 200'000;  // newest probe samples kept per session, >= 1
  // Estimated memory (memory_estimate.h) of one session, and of all open sessions, bytes.
  int64_t max_session_bytes = int64_t{2} << 30;
  int64_t max_total_bytes = int64_t{8} << 30;
  // With a state directory: the estimated checkpoint bytes (memory_estimate.h) of all sessions,
  // plus room to rewrite the largest one, at most this.
  int64_t max_state_bytes = 0;
};

// Sessions kept on disk (sphd --state_dir): every session is a file in `store`, written every
// `every_seconds` of wall time and every `every_steps` steps (0: not by that measure) and at
// shutdown (save_all), removed when the session is deleted or expires.
struct DurableOptions {
  StateStore* store = nullptr;  // null: sessions live in memory only
  double every_seconds = 300;
  int64_t every_steps = 0;
  std::string server_version;  // written into each file
  // A session's failed writes in a row are logged at most once per this many seconds, with a
  // count of those left out (Session::make_durable).
  double error_log_every_seconds = 60;
};

class SessionManager {
 public:
  SessionManager(Limits limits, int threads_per_session, DurableOptions durable = {});

  // A session being built (or uploaded), counted against max_sessions and max_total_bytes with
  // its estimated bytes until it is registered or given up (the reservation ends).
  class Reservation {
   public:
    Reservation(SessionManager* manager, double bytes, double state_bytes)
        : manager_(manager), bytes_(bytes), state_bytes_(state_bytes) {}
    ~Reservation();
    Reservation(const Reservation&) = delete;
    Reservation& operator=(const Reservation&) = delete;

   private:
    SessionManager* manager_;
    double bytes_, state_bytes_;
  };

  // Converts and compiles the scene, then registers the session, named "sessions/{session_id}"
  // (empty: a fresh id). INVALID_ARGUMENT (field path in the message) for a bad scene or
  // session_id; ALREADY_EXISTS for a name in use; RESOURCE_EXHAUSTED naming max_sessions,
  // max_particles_per_session, max_total_particles, max_session_bytes, max_total_bytes or (with
  // a state directory) max_state_bytes. The memory and disk limits are judged from the scene's
  // estimate before anything is built.
  absl::StatusOr<std::shared_ptr<Session>> create(const v1::Scene& scene,
                                                  const std::string& session_id = "");
  // Creates a session that continues the checkpoint file `checkpoint` (checkpoint.h), within
  // the same limits. INVALID_ARGUMENT "checkpoint: ..." naming what is wrong with the file, or
  // the field path of a bad scene in it. `reserved`: the reservation reserve_restore() made
  // for it, if any.
  absl::StatusOr<std::shared_ptr<Session>> restore(std::string_view checkpoint,
                                                   const std::string& session_id = "",
                                                   std::unique_ptr<Reservation> reserved = nullptr);
  // For a checkpoint being uploaded, as soon as its header is in: whether a session could be
  // made from it (its scene valid, within the limits, the file's length at most
  // max_session_bytes, the checkpoint being a part of the session it restores, session_id
  // free), with the errors of restore(); if so, a reservation that counts the session (and so
  // the upload) against the limits until restore() takes it over.
  absl::StatusOr<std::unique_ptr<Reservation>> reserve_restore(const v1::CheckpointHeader& header,
                                                               uint64_t file_bytes,
                                                               const std::string& session_id);
  // A new session with a copy of the complete state of session `name` (Session::continuation),
  // within the same limits. NOT_FOUND for an unknown session.
  absl::StatusOr<std::shared_ptr<Session>> fork(const std::string& name,
                                                const std::string& session_id = "");
  // INVALID_ARGUMENT for a malformed name, NOT_FOUND for an unknown one.
  absl::StatusOr<std::shared_ptr<Session>> get(const std::string& name) const;
  std::vector<std::shared_ptr<Session>> list() const;
  absl::Status remove(const std::string& name);
  // Deletes sessions idle for longer than the limit; returns their names.
  std::vector<std::string> expire_idle();
  // Ends every session's streams (shutdown).
  void close_all();

  // With a state directory. At start, before serving: restores every file in it as the session
  // it names (its provenance and creation time included, its file counted as written); a file
  // that cannot be restored (corrupt, truncated, another format version or build, over a limit)
  // is moved to DIR/quarantine/ with an error log line naming the fault, and the rest still load.
  struct StartupRestore {
    int restored = 0, quarantined = 0;
    double seconds = 0;
  };
  StartupRestore restore_from_store();
  // For a timer: writes the sessions that are due (Session::save_if_due).
  void save_due();
  // Writes every session whose state changed since its last write (shutdown, once calls ended).
  struct SaveAll {
    int written = 0, failed = 0;
    double seconds = 0;
  };
  SaveAll save_all();
  // The state directory as GetServerInfo reports it (unset without one).
  v1::StateDirStatus state_dir_status() const;
  bool durable() const { return durable_.store != nullptr; }

  int size() const;
  int64_t total_particles() const;
  int64_t total_bytes() const;  // estimated memory of the open sessions
  const Limits& limits() const { return limits_; }

 private:
  // A scene converted and validated (once), with its estimated bytes.
  struct CheckedScene {
    ValidScene scene;
    double bytes = 0;
    double state_bytes = 0;  // its checkpoint's
  };
  // Converts and validates the scene and checks its estimated bytes against max_session_bytes.
  absl::StatusOr<CheckedScene> check_scene(const v1::Scene& scene) const;
  // The same for a checkpoint's scene, and the file's length against max_session_bytes.
  absl::StatusOr<CheckedScene> check_checkpoint(const v1::CheckpointHeader& header,
                                                uint64_t file_bytes) const;
  // Checks max_sessions, max_total_bytes (with the sessions being built) and the name, then
  // counts `bytes` as being built until the returned reservation ends.
  absl::StatusOr<std::unique_ptr<Reservation>> reserve(double bytes, double state_bytes,
                                                       const std::string& session_id);
  // restore(); `as_itself`: the session the file was taken from, come back (its provenance and
  // creation time), not a new one continuing it.
  absl::StatusOr<std::shared_ptr<Session>> restore_impl(std::string_view checkpoint,
                                                        const std::string& session_id,
                                                        std::unique_ptr<Reservation> reserved,
                                                        bool as_itself);
  // Registers a built session (under mutex_): the limits once more, with its real counts.
  absl::StatusOr<std::shared_ptr<Session>> add_locked(std::shared_ptr<Session> session);
  // The name for `session_id` (empty: a fresh one); INVALID_ARGUMENT, ALREADY_EXISTS (mutex_
  // held).
  absl::StatusOr<std::string> name_for_locked(const std::string& session_id);
  absl::Status check_counts_locked(double bytes, double state_bytes) const;
  absl::Status check_state_bytes(double state_bytes, double held, double largest) const;
  absl::Status check_name(const std::string& name) const;
  std::string new_name();

  const Limits limits_;
  const int threads_per_session_;
  const DurableOptions durable_;
  mutable std::mutex mutex_;
  std::map<std::string, std::shared_ptr<Session>> sessions_;
  int64_t total_particles_ = 0;
  int64_t total_bytes_ = 0;   // estimated bytes of the registered sessions
  double pending_bytes_ = 0;  // estimated bytes of the sessions being built
  int pending_sessions_ = 0;
  int64_t total_state_bytes_ = 0;   // estimated checkpoint bytes of the registered sessions
  double pending_state_bytes_ = 0;  // and of those being built
  StartupRestore startup_;
  std::mt19937_64 rng_;
};

}  // namespace sph::service
