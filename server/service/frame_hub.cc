#include "server/service/frame_hub.h"

#include <algorithm>

#include "server/service/session.h"

namespace sph::service {

std::optional<Subscriber::Item> Subscriber::pop(std::chrono::milliseconds timeout) {
  std::unique_lock lock(mutex_);
  cv_.wait_for(lock, timeout, [&] { return !queue_.empty() || closed_; });
  if (queue_.empty()) return std::nullopt;
  Item item{std::move(queue_.front()), missed_};
  queue_.pop_front();
  missed_ = 0;
  cv_.notify_all();  // room for a waiting lossless publisher
  return item;
}

void Subscriber::close() {
  std::lock_guard lock(mutex_);
  closed_ = true;
  cv_.notify_all();
}

bool Subscriber::closed() const {
  std::lock_guard lock(mutex_);
  return closed_;
}

bool Subscriber::deliver(std::shared_ptr<const FrameData> frame,
                         const std::function<bool()>& should_stop) {
  std::unique_lock lock(mutex_);
  if (closed_) return true;  // a gone reader does not hold anyone up
  if (!lossless_) {
    if (!queue_.empty()) {
      queue_.clear();
      ++missed_;
    }
    queue_.push_back(std::move(frame));
    cv_.notify_all();
    return true;
  }
  while (queue_.size() >= kLosslessCapacity && !closed_) {
    if (should_stop()) return false;
    cv_.wait_for(lock, std::chrono::milliseconds(20));
  }
  if (!closed_) queue_.push_back(std::move(frame));
  cv_.notify_all();
  return true;
}

std::shared_ptr<Subscriber> FrameHub::subscribe(const FieldMask& mask, bool lossless) {
  auto s = std::make_shared<Subscriber>(lossless, mask.solids);
  std::lock_guard lock(mutex_);
  if (closed_) {
    s->close();
  } else {
    subscribers_.push_back({s, std::make_shared<FieldMask>(mask)});
  }
  return s;
}

void FrameHub::unsubscribe(const std::shared_ptr<Subscriber>& s) {
  s->close();
  std::lock_guard lock(mutex_);
  std::erase_if(subscribers_, [&](const Entry& e) { return e.subscriber == s; });
}

FieldMask FrameHub::wanted() const {
  FieldMask m;
  std::lock_guard lock(mutex_);
  for (const Entry& e : subscribers_) m |= *e.mask;
  return m;
}

bool FrameHub::has_subscribers() const {
  std::lock_guard lock(mutex_);
  return !subscribers_.empty();
}

bool FrameHub::publish(const std::shared_ptr<const FrameData>& frame,
                       const std::function<bool()>& should_stop) {
  std::vector<std::shared_ptr<Subscriber>> targets;
  {
    std::lock_guard lock(mutex_);
    for (const Entry& e : subscribers_) targets.push_back(e.subscriber);
  }
  for (const auto& s : targets) {
    if (!s->deliver(frame, should_stop)) return false;
  }
  return true;
}

void FrameHub::close_all() {
  std::vector<std::shared_ptr<Subscriber>> targets;
  {
    std::lock_guard lock(mutex_);
    closed_ = true;
    for (const Entry& e : subscribers_) targets.push_back(e.subscriber);
  }
  for (const auto& s : targets) s->close();
}

std::shared_ptr<const FrameData> fluid_only(const FrameData& f) {
  auto out = std::make_shared<FrameData>();
  FrameData& o = *out;
  o.dimension = f.dimension;
  o.step = f.step;
  o.time = f.time;
  o.num_particles = f.num_fluid;
  o.num_fluid = f.num_fluid;
  o.domain_lo = f.domain_lo;
  o.domain_hi = f.domain_hi;
  o.spacing = f.spacing;
  o.diagnostics = f.diagnostics;
  o.probes = f.probes;
  o.bodies = f.bodies;
  const size_t n = static_cast<size_t>(f.num_fluid), d = static_cast<size_t>(f.dimension);
  auto head = [](const auto& v, size_t k) {
    return std::decay_t<decltype(v)>(v.begin(), v.begin() + std::min(k, v.size()));
  };
  o.position = head(f.position, n * d);
  o.velocity = head(f.velocity, n * d);
  o.density = head(f.density, n);
  o.pressure = head(f.pressure, n);
  o.kind = head(f.kind, n);
  o.id = head(f.id, n);
  return out;
}

}  // namespace sph::service
