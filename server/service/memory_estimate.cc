#include "server/service/memory_estimate.h"

#include <cmath>

#include "absl/strings/str_format.h"
#include "server/service/probe_log.h"

namespace sph::service {

SessionSize session_size(const Scene& scene, const SceneSize& estimate) {
  const SceneTerms terms = terms_of(scene);
  return {.state = state_counts(terms, estimate), .probes = terms.probes};
}

template <int Dim>
SessionSize session_size(const Model<Dim>& m) {
  return {.state = state_counts(m), .probes = m.probes.size()};
}

template SessionSize session_size<2>(const Model<2>&);
template SessionSize session_size<3>(const Model<3>&);

double estimate_session_bytes(const SessionSize& s, int64_t max_probe_samples) {
  const StateCounts& c = s.state;
  // Three frames of every field of every particle (fluid and solid): the snapshot (doubles) and
  // its chunks encoded in single precision (the default encoding).
  const double d = c.dimension, index = 4, kind = 1;
  const double snapshot = 2 * 8 * d + 2 * 8 + kind + index;
  const double encoded = 2 * 4 * d + 2 * 4 + kind + index;
  const double per_frame_particle = snapshot + encoded;
  const double frames = 3 * per_frame_particle * (c.fluid + c.solid);
  const double probes =
      s.probes == 0 ? 0
                    : static_cast<double>(ProbeLog::bytes_at_capacity(s.probes, max_probe_samples));
  return estimate_state_bytes(c).total() + frames + probes;
}

double estimate_checkpoint_bytes(const SessionSize& s, int64_t max_probe_samples,
                                 size_t scene_bytes) {
  // The header: the scene, the diagnostics and provenance, the probe names and one entry of
  // about 40 bytes per section, within 4 KiB beside the scene; each section padded to 8 bytes.
  const double header = 24 + static_cast<double>(scene_bytes) + 4096 + 64.0 * s.probes;
  const double d = s.state.dimension, n = s.state.fluid;
  const double particles = n * (2 * 8 * d + 8) + 8 * std::ceil(n * 4 / 8);
  const double probes =
      s.probes == 0 ? 0 : static_cast<double>(max_probe_samples) * (8 + 8 + 8.0 * s.probes) + 3 * 8;
  return header + particles + probes + 7 * 8;
}

std::string human_bytes(double b) {
  constexpr double kKiB = 1024, kMiB = kKiB * 1024, kGiB = kMiB * 1024, kTiB = kGiB * 1024;
  if (b >= kTiB) return absl::StrFormat("%.3g TiB", b / kTiB);
  if (b >= kGiB) return absl::StrFormat("%.3g GiB", b / kGiB);
  if (b >= kMiB) return absl::StrFormat("%.3g MiB", b / kMiB);
  if (b >= kKiB) return absl::StrFormat("%.3g KiB", b / kKiB);
  return absl::StrFormat("%.0f B", b);
}

}  // namespace sph::service
