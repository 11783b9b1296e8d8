// What a transport-free handler needs to know of the call it serves, so that handlers run and are
// tested without gRPC: whether the client gave up, whether the server is stopping, and by when
// the answer is due. The gRPC adapter fills one from its ServerContext.
#pragma once

#include <atomic>
#include <chrono>
#include <functional>

namespace sph::service {

struct CallSignals {
  using Clock = std::chrono::system_clock;
  std::function<bool()> cancelled = [] { return false; };      // the client cancelled the call
  std::function<bool()> shutting_down = [] { return false; };  // the server is stopping
  Clock::time_point deadline = Clock::time_point::max();       // max(): none

  // When work must stop for the reply still to arrive before the deadline: 1/10 of the time
  // left before it, at most 100 ms. max() without a deadline.
  Clock::time_point stop_time() const;
};

// A stop request shared between a waiting call and the job it waits for: set by the call, or
// the call's stop time passed.
struct StopSignal {
  std::atomic<bool> stop{false};
  CallSignals::Clock::time_point stop_at = CallSignals::Clock::time_point::max();

  bool deadline_hit() const { return CallSignals::Clock::now() >= stop_at; }
  bool operator()() const { return stop.load() || deadline_hit(); }
};

}  // namespace sph::service
