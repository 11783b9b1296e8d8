#include "server/service/call_signals.h"

#include <algorithm>

namespace sph::service {

CallSignals::Clock::time_point CallSignals::stop_time() const {
  if (deadline == Clock::time_point::max()) return deadline;
  const auto left = deadline - Clock::now();
  const auto margin = std::min<Clock::duration>(std::chrono::milliseconds(100), left / 10);
  return deadline - margin;
}

}  // namespace sph::service
