#include "server/engine/time_step.h"

#include <algorithm>
#include <cmath>

namespace sph {

template <int Dim>
TimeStepChoice choose_time_step(const Model<Dim>& model, const Parallel& par, const State<Dim>& s,
                                Real limit) {
  const int64_t n = static_cast<int64_t>(s.num_fluid());
  Real v2max = 0, a2max = 0;
#pragma omp parallel for num_threads(par.threads) schedule(static) reduction(max : v2max, a2max)
  for (int64_t i = 0; i < n; ++i) {
    v2max = std::max(v2max, s.v[i].squaredNorm());
    a2max = std::max(a2max, s.a[i].squaredNorm());
  }
  TimeStepChoice c;
  c.max_speed = std::sqrt(v2max);
  c.max_accel = std::sqrt(a2max);
  const TimeStepParams& tp = model.time_step;
  if (tp.mode == TimeStepMode::kFixed) {
    c.dt = tp.dt;
    c.reason = DtReason::kFixed;
  } else {
    const Real l = model.smoothing_length;
    c.dt = tp.cfl * l / (model.signal_speed + c.max_speed);
    c.reason = DtReason::kAcoustic;
    if (c.max_accel > 0) {
      const Real dt_f = tp.force_factor * std::sqrt(l / c.max_accel);
      if (dt_f < c.dt) c = {dt_f, DtReason::kForce, c.max_speed, c.max_accel};
    }
    if (const auto* lv = std::get_if<LaminarViscosity>(&model.viscosity)) {
      const Real dt_v = tp.viscous_factor * l * l / lv->nu;
      if (dt_v < c.dt) c = {dt_v, DtReason::kViscous, c.max_speed, c.max_accel};
    }
    if (tp.dt > 0 && tp.dt < c.dt) {
      c.dt = tp.dt;
      c.reason = DtReason::kCap;
    }
  }
  if (limit < c.dt) {
    c.dt = limit;
    c.reason = DtReason::kLimit;
  }
  return c;
}

template TimeStepChoice choose_time_step<2>(const Model<2>&, const Parallel&, const State<2>&,
                                            Real);
template TimeStepChoice choose_time_step<3>(const Model<3>&, const Parallel&, const State<3>&,
                                            Real);

}  // namespace sph
