// sphctl's plumbing: command-line parsing, the connection to sphd, exit codes, output.
#pragma once

#include <atomic>
#include <cstdint>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "grpcpp/grpcpp.h"
#include "sph/v1/simulation_service.grpc.pb.h"

namespace sph::cli {

// Exit codes (stable: scripts depend on them).
enum ExitCode : int {
  kOk = 0,
  kError = 1,            // anything else (I/O, internal)
  kUsage = 2,            // bad flags or arguments
  kNotFound = 3,         // unknown session or file
  kInvalid = 4,          // invalid scene or request (the message names the field)
  kDiverged = 5,         // the session diverged (the diagnosis is printed)
  kUnavailable = 6,      // server unreachable, shutting down, or not serving
  kUnauthenticated = 7,  // missing or wrong token
  kInterrupted = 130,    // Ctrl-C (SIGINT) or SIGTERM during `run` (128 + SIGINT, as shells do)
};

// Parsed command line: global flags, the command, its flags and positional arguments.
struct Args {
  std::map<std::string, std::string> flags;  // "--name" -> value ("true" for switches)
  std::vector<std::string> positional;
  bool has(const std::string& name) const { return flags.count(name) > 0; }
  std::string get(const std::string& name, const std::string& fallback = "") const;
};

// Flag specs: name -> takes a value.
using FlagSpec = std::map<std::string, bool>;

// Parses argv[begin, end) against `spec`; "--name value", "--name=value" and switches.
// INVALID_ARGUMENT naming the flag for an unknown flag or a missing value.
absl::Status parse_args(const std::vector<std::string>& argv, const FlagSpec& spec, Args* out);

// Global options, shared by every command.
struct Globals {
  std::string server = "127.0.0.1:50051";
  std::string token;   // bearer token, empty = none
  std::string tls_ca;  // PEM file; non-empty = TLS
  double timeout = 0;  // seconds per call, 0 = none
  bool json = false;   // JSON lines on stdout
  bool quiet = false;  // no progress, no informational lines
};

class Client {
 public:
  // INVALID_ARGUMENT if the CA file cannot be read.
  static absl::StatusOr<std::unique_ptr<Client>> connect(const Globals& g);
  // A context with the token and the deadline set.
  std::unique_ptr<grpc::ClientContext> context(double timeout_override = -1) const;
  v1::SimulationService::Stub* stub() { return stub_.get(); }
  std::shared_ptr<grpc::Channel> channel() { return channel_; }

 private:
  Globals g_;
  std::shared_ptr<grpc::Channel> channel_;
  std::unique_ptr<v1::SimulationService::Stub> stub_;
};

// The exit code for a failed call, and the message printed for it.
int exit_code_for(const grpc::Status& st);
int exit_code_for(const absl::Status& st);

// A failed call's message for a person: a server that cannot be reached or a host that does not
// resolve is said so, naming the address and what to do (start sphd, give --server HOST:PORT),
// instead of gRPC's raw text; any other status keeps the server's message.
std::string describe(const Globals& g, const grpc::Status& st);
// The same status as an absl::Status, with describe()'s message.
absl::Status to_absl(const Globals& g, const grpc::Status& st);

// The whole of the file at `path`. NOT_FOUND naming the file, `what` it is for ("the scene
// file") and the system's reason (strerror) when it cannot be opened or read.
absl::StatusOr<std::string> read_file(const std::string& path, const std::string& what);

// A session's name from a command-line argument: "sessions/ID" as given, a bare "ID" prefixed.
std::string session_name(const std::string& arg);

// Ctrl-C (SIGINT) and SIGTERM taken by a thread of their own, so that a command can clean up
// (run deletes its session) instead of dying in the middle of a call: the signal cancels the
// call in progress and sets fired(). A second signal ends the process at once (exit 130).
class Interrupts {
 public:
  // Blocks both signals in this thread and in the threads it starts later (gRPC's), so call it
  // before the channel is made; starts the thread that waits for them.
  Interrupts();
  bool fired() const { return state_->fired.load(); }
  // Cancels `ctx` if a signal comes while it is set (nullptr: none); a signal that came before
  // cancels it at once.
  void set_call(grpc::ClientContext* ctx);

 private:
  struct State {  // shared with the waiting thread, which outlives this object
    std::atomic<bool> fired{false};
    std::mutex m;
    grpc::ClientContext* call = nullptr;
  };
  std::shared_ptr<State> state_ = std::make_shared<State>();
};

// Prints "sphctl: <message>" (or a JSON error object with --json) on stderr; returns `code`.
int fail(const Globals& g, int code, const std::string& message);

// A protobuf message as one line of JSON (proto field names).
std::string to_json_line(const google::protobuf::Message& m);

// The frame grid of a stream (StreamFramesRequest.every_time_origin, every_steps_origin): the
// index k of the first frame time origin + k every_time at or after `time` (within 1e-6
// intervals past one counts as on it), or of the first step origin + k every_steps at or after
// `step`; 0 before the origin. The same formulas as sphd's (server/service/frame_stream.h), so
// that a resumed stream numbers its frames as the server lands them.
int64_t first_frame_on_grid(double origin, double every_time, double time);
int64_t first_frame_on_step_grid(int64_t origin, int64_t every_steps, int64_t step);

// Progress on stderr, only when stderr is a terminal and not --quiet.
class Progress {
 public:
  // `t_end` is the target in `unit` (simulated seconds, or steps for a step count).
  Progress(const Globals& g, double t_end, std::string unit = "s");
  ~Progress();
  void update(double t, int64_t frames, int64_t steps);

 private:
  bool on_ = false;
  double t_end_ = 0, t_start_ = -1;
  int64_t steps_start_ = 0;
  double wall_start_ = 0;
  std::string unit_;
};

}  // namespace sph::cli
