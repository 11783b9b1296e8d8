// Fan-out of one session's frames to its viewers (the stream that drives the session and any
// streams that watch it).
//
// Each subscriber has its own mailbox: LOSSLESS holds up to two frames and makes publish() wait
// for room, so the simulation runs at the slowest lossless reader's pace; LATEST_ONLY holds one
// frame, replaced by each newer one, counting the frames its reader missed, so a slow viewer
// never slows the simulation or grows the server's memory.
#pragma once

#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <deque>
#include <functional>
#include <memory>
#include <mutex>
#include <optional>
#include <vector>

#include "server/service/frame_data.h"
#include "sph/v1/simulation_service.pb.h"

namespace sph::service {

struct FieldMask;

class Subscriber {
 public:
  Subscriber(bool lossless, bool wants_solids) : lossless_(lossless), wants_solids_(wants_solids) {}

  struct Item {
    std::shared_ptr<const FrameData> frame;
    int64_t missed = 0;  // frames dropped before this one (LATEST_ONLY)
  };
  // Waits up to `timeout` for the next frame; nullopt on timeout or once closed and drained.
  std::optional<Item> pop(std::chrono::milliseconds timeout);
  // No more frames will come (session deleted, server stopping, reader gone).
  void close();
  bool closed() const;
  bool lossless() const { return lossless_; }
  bool wants_solids() const { return wants_solids_; }

 private:
  friend class FrameHub;
  // Returns false if the frame could not be delivered because should_stop() turned true.
  bool deliver(std::shared_ptr<const FrameData> frame, const std::function<bool()>& should_stop);

  static constexpr size_t kLosslessCapacity = 2;
  const bool lossless_;
  const bool wants_solids_;
  mutable std::mutex mutex_;
  std::condition_variable cv_;
  std::deque<std::shared_ptr<const FrameData>> queue_;
  int64_t missed_ = 0;
  bool closed_ = false;
};

class FrameHub {
 public:
  // A subscriber with `mask`'s fields. The caller unsubscribes when its stream ends.
  std::shared_ptr<Subscriber> subscribe(const FieldMask& mask, bool lossless);
  void unsubscribe(const std::shared_ptr<Subscriber>& s);
  // The union of the fields the current subscribers want.
  FieldMask wanted() const;
  bool has_subscribers() const;
  // Hands `frame` to every subscriber (waiting for lossless ones). False if should_stop() ended
  // a wait first.
  bool publish(const std::shared_ptr<const FrameData>& frame,
               const std::function<bool()>& should_stop);
  // Closes every mailbox; later subscribers are closed at once.
  void close_all();

 private:
  struct Entry {
    std::shared_ptr<Subscriber> subscriber;
    std::shared_ptr<FieldMask> mask;
  };
  mutable std::mutex mutex_;
  std::vector<Entry> subscribers_;
  bool closed_ = false;
};

// The fluid rows of a frame that also holds solids (for a reader that asked for fluid only).
std::shared_ptr<const FrameData> fluid_only(const FrameData& frame);

}  // namespace sph::service
