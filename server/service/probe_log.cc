#include "server/service/probe_log.h"

#include <algorithm>

#include "server/engine/check.h"

namespace sph::service {

ProbeLog::ProbeLog(std::vector<std::string> names, int64_t capacity)
    : names_(std::move(names)), capacity_(std::max<int64_t>(1, capacity)) {}

void ProbeLog::append(int64_t step, double time, std::span<const double> values) {
  const size_t k = names_.size();
  SPH_CHECK(values.size() == k, "ProbeLog::append: ", values.size(), " values for ", k, " probes");
  if (kept() < capacity_) {
    steps_.push_back(step);
    times_.push_back(time);
    values_.insert(values_.end(), values.begin(), values.end());
  } else {
    const size_t at = slot(total_);
    steps_[at] = step;
    times_[at] = time;
    std::copy(values.begin(), values.end(), values_.begin() + static_cast<std::ptrdiff_t>(at * k));
  }
  ++total_;
}

void ProbeLog::clear() {
  total_ = 0;
  base_ = 0;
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
    const size_t at = slot(i);
    out->add_steps(steps_[at]);
    out->add_times(times_[at]);
    for (size_t p = 0; p < k; ++p) out->add_values(values_[at * k + p]);
  }
  return end;
}

ProbeLog::Samples ProbeLog::kept_samples() const {
  Samples out;
  out.total = total_;
  const size_t k = names_.size();
  const int64_t n = kept();
  out.steps.reserve(n);
  out.times.reserve(n);
  out.values.reserve(n * k);
  for (int64_t i = first_kept(); i < total_; ++i) {
    const size_t at = slot(i);
    out.steps.push_back(steps_[at]);
    out.times.push_back(times_[at]);
    out.values.insert(out.values.end(), values_.begin() + static_cast<std::ptrdiff_t>(at * k),
                      values_.begin() + static_cast<std::ptrdiff_t>((at + 1) * k));
  }
  return out;
}

void ProbeLog::restore(const Samples& s) {
  const size_t k = names_.size();
  const int64_t n = static_cast<int64_t>(s.steps.size());
  SPH_CHECK(
      s.times.size() == s.steps.size() && s.values.size() == s.steps.size() * k && n <= s.total,
      "ProbeLog::restore: ", s.steps.size(), " steps, ", s.times.size(), " times, ",
      s.values.size(), " values, total ", s.total);
  clear();
  // The newest capacity() samples, appended from index s.total - keep on.
  const int64_t keep = std::min(n, capacity_);
  total_ = base_ = s.total - keep;
  for (int64_t j = n - keep; j < n; ++j) {
    append(s.steps[j], s.times[j],
           std::span<const double>(s.values.data() + static_cast<size_t>(j) * k, k));
  }
}

int64_t ProbeLog::bytes_at_capacity(size_t num_probes, int64_t capacity) {
  return capacity *
         static_cast<int64_t>(sizeof(int64_t) + sizeof(double) + num_probes * sizeof(double));
}

}  // namespace sph::service
