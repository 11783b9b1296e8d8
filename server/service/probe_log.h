// The probe samples of one session (Scene.probes): the newest `capacity` kept, older ones
// counted as dropped. Sample indices count from t = 0 (index 0 is the sample at step 0) and run
// on across the drop; a reset starts them over.
//
// Not thread-safe: the session guards it with its own mutex.
#pragma once

#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "sph/v1/simulation_service.pb.h"

namespace sph::service {

class ProbeLog {
 public:
  // `names` in scene order (one value per name per sample); capacity >= 1 samples.
  ProbeLog(std::vector<std::string> names, int64_t capacity);

  size_t num_probes() const { return names_.size(); }
  const std::vector<std::string>& names() const { return names_; }
  int64_t capacity() const { return capacity_; }
  // Samples taken since t = 0; the next sample's index.
  int64_t total() const { return total_; }
  // Index of the oldest sample kept; also how many were dropped.
  int64_t first_kept() const { return total_ - kept(); }

  // Appends a sample taken after `step` steps at `time` s; values.size() == num_probes().
  void append(int64_t step, double time, std::span<const double> values);
  // Forgets every sample (a reset).
  void clear();

  // Writes samples [max(since, first_kept()), ...) to `out`, at most `max_samples` of them
  // (>= 0; 0 = none) and none at or past total(); names and samples_dropped always. Returns the
  // index after the last one written (since, or first_kept(), when none are).
  int64_t copy(int64_t since, int64_t max_samples, v1::ProbeSamples* out) const;

  // Bytes the log can grow to (its ring at capacity).
  static int64_t bytes_at_capacity(size_t num_probes, int64_t capacity);

  // The kept samples in order, oldest first, and the count since t = 0 (for a checkpoint).
  struct Samples {
    int64_t total = 0;           // samples taken since t = 0
    std::vector<int64_t> steps;  // the kept ones, oldest first
    std::vector<double> times;   // s
    std::vector<double> values;  // num_probes() per sample
  };
  Samples kept_samples() const;
  // Replaces the log by `samples` (a restore): keeps the newest capacity() of them, the older
  // ones count as dropped. Expects steps.size() == times.size() <= total and values.size() ==
  // steps.size() * num_probes() (checked; a violation aborts).
  void restore(const Samples& samples);

 private:
  int64_t kept() const { return static_cast<int64_t>(steps_.size()); }
  size_t slot(int64_t i) const { return static_cast<size_t>((i - base_) % capacity_); }

  const std::vector<std::string> names_;
  const int64_t capacity_;
  int64_t total_ = 0;
  int64_t base_ = 0;  // the first sample index stored since the last clear() or restore()
  // Ring, grown up to capacity: sample i lives in slot (i - base_) % capacity.
  std::vector<int64_t> steps_;
  std::vector<double> times_;   // s
  std::vector<double> values_;  // slot-major, num_probes() per slot
};

}  // namespace sph::service
