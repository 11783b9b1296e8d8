#include "server/service/memory_estimate.h"

#include "absl/strings/str_format.h"
#include "server/service/probe_log.h"

namespace sph::service {

SessionSize session_size(const Scene& scene, const SceneSize& estimate) {
  SessionSize s;
  s.dimension = scene.dimension;
  s.fluid = estimate.fluid;
  s.solid = estimate.solid;
  s.grid_cells = estimate.grid_cells;
  s.probes = scene.probes.size();
  s.continuity = std::holds_alternative<ContinuityDensityParams>(scene.fluid.density);
  s.shifting = scene.fluid.shifting.has_value();
  return s;
}

template <int Dim>
SessionSize session_size(const Model<Dim>& m) {
  SessionSize s;
  s.dimension = Dim;
  s.fluid = static_cast<double>(m.num_fluid());
  s.solid = static_cast<double>(m.num_solid());
  s.grid_cells = static_cast<double>(m.grid.num_cells());
  s.probes = m.probes.size();
  s.continuity = m.terms.continuity;
  s.shifting = m.terms.shifting;
  return s;
}

template SessionSize session_size<2>(const Model<2>&);
template SessionSize session_size<3>(const Model<3>&);

double estimate_session_bytes(const SessionSize& s, int64_t max_probe_samples) {
  const double vec = 8.0 * s.dimension, real = 8, index = 4;
  // The state (see the header), then the model's copy of the initial particles.
  double per_fluid = (s.shifting ? 6 : 5) * vec + (s.continuity ? 6 : 5) * real + 4 * index;
  per_fluid += 2 * vec + real + (s.continuity ? real : 0);
  const double per_solid = vec + real;
  // Three frame snapshots of every field of every particle (fluid and solid).
  const double per_frame_particle = 2 * vec + 2 * real + 1 + index;
  const double frames = 3 * per_frame_particle * (s.fluid + s.solid);
  const double grid = 2 * index * (s.grid_cells + 1);
  const double probes =
      s.probes == 0 ? 0
                    : static_cast<double>(ProbeLog::bytes_at_capacity(s.probes, max_probe_samples));
  return per_fluid * s.fluid + per_solid * s.solid + frames + grid + probes;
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
