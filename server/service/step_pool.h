// The server's own workers: sessions step here, never on gRPC's threads. With a core budget C
// and T threads per session there are C / T workers, so running sessions times threads per
// session never exceeds the budget; further jobs wait in a FIFO queue.
#pragma once

#include <condition_variable>
#include <deque>
#include <functional>
#include <future>
#include <mutex>
#include <thread>
#include <vector>

namespace sph::service {

class StepPool {
 public:
  explicit StepPool(int workers);
  ~StepPool();  // finishes queued jobs, then joins
  StepPool(const StepPool&) = delete;
  StepPool& operator=(const StepPool&) = delete;

  std::future<void> submit(std::function<void()> job);
  int workers() const { return static_cast<int>(threads_.size()); }

 private:
  void loop();
  std::mutex mutex_;
  std::condition_variable cv_;
  std::deque<std::packaged_task<void()>> queue_;
  bool stopping_ = false;
  std::vector<std::thread> threads_;
};

}  // namespace sph::service
