#include "server/service/probe_log.h"

#include <algorithm>
#include <cstdio>
#include <cstdlib>

namespace sph::service {

ProbeLog::ProbeLog(std::vector<std::string> names, int64_t capacity)
    : names_(std::move(names)), capacity_(std::max<int64_t>(1, capacity)) {}

void ProbeLog::append(int64_t step, double time, std::span<const double> values) {
  const size_t k = names_.size();
  if (values.size() != k) {
    std::fprintf(stderr, "ProbeLog::append: %zu values for %zu probes\n", values.size(), k);
    std::abort();
  }
  if (kept() < capacity_) {
    steps_.push_back(step);
    times_.push_back(time);
    values_.insert(values_.end(), values.begin(), values.end());
  } else {
    const size_t slot = static_cast<size_t>(total_ % capacity_);
    steps_[slot] = step;
    times_[slot] = time;
    std::copy(values.begin(), values.end(),
              values_.begin() + static_cast<std::ptrdiff_t>(slot * k));
  }
  ++total_;
}

void ProbeLog::clear() {
  total_ = 0;
  steps_.clear();
  times_.clear();
  values_.clear();
}

int64_t ProbeLog::copy(int64_t since, int64_t max_samples, v1::ProbeSamples* out) const {
  out->Clear();
  for (const std::string& n : names_) out->add_names(n);
  out->set_samples_dropped(first_kept());
  const int64_t begin = std::max(since, first_kept());
  const int64_t end = std::min(total_, begin + std::max<int64_t>(0, max_samples));
  out->set_first_sample(begin);
  if (end <= begin) return begin;
  const size_t k = names_.size();
  const int64_t n = end - begin;
  out->mutable_steps()->Reserve(static_cast<int>(n));
  out->mutable_times()->Reserve(static_cast<int>(n));
  out->mutable_values()->Reserve(static_cast<int>(n * static_cast<int64_t>(k)));
  for (int64_t i = begin; i < end; ++i) {
    const size_t slot = static_cast<size_t>(i % capacity_);
    out->add_steps(steps_[slot]);
    out->add_times(times_[slot]);
    for (size_t p = 0; p < k; ++p) out->add_values(values_[slot * k + p]);
  }
  return end;
}

int64_t ProbeLog::bytes_at_capacity(size_t num_probes, int64_t capacity) {
  return capacity *
         static_cast<int64_t>(sizeof(int64_t) + sizeof(double) + num_probes * sizeof(double));
}

}  // namespace sph::service
