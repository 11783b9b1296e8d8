#include "server/engine/integrate.h"

#include <cmath>
#include <limits>

namespace sph {

template <int Dim>
void integrate(const Model<Dim>& model, const Parallel& par, Real dt, Real max_speed,
               State<Dim>* s) {
  const int64_t n = static_cast<int64_t>(s->num_fluid());
  s->x_next.resize(n);
  s->v_next.resize(n);
  const bool reflect = model.terms.reflect_walls;
  const bool periodic = model.terms.periodic;
  const Vec<Dim> lo = model.domain_lo, hi = model.domain_hi;
  const Real pad = model.wall_padding;
  const ReflectWalls* walls = std::get_if<ReflectWalls>(&model.walls);
  const ParticleShifting* shifting = model.shifting ? &*model.shifting : nullptr;
  const Real shift = shifting ? shifting->step_factor(max_speed, dt) : 0;
  const Real max_shift2 = shifting ? shifting->max_shift2 : 0;
  const bool contact = model.terms.wall_contact;
  int64_t contacts = 0;
#pragma omp parallel for num_threads(par.threads) schedule(static) reduction(+ : contacts)
  for (int64_t i = 0; i < n; ++i) {
    Vec<Dim> v = s->v[i] + dt * s->a[i];
    Vec<Dim> x = s->x[i] + dt * v;
    if (shifting) {
      Vec<Dim> dr = -shift * s->shift[i];
      const Real d2 = dr.squaredNorm();
      if (d2 > max_shift2) dr *= std::sqrt(max_shift2 / d2);
      x += dr;
    }
    if (reflect || periodic) {
      for (int d = 0; d < Dim; ++d) {
        if (model.periodic[d]) {
          const Real L = hi[d] - lo[d];
          if (x[d] < lo[d]) x[d] += L;
          if (x[d] >= hi[d]) x[d] -= L;
          // A particle more than one period away is garbage; the monitor reports it.
        } else if (reflect) {
          // An open face reflects nothing: the commit removes what crosses it.
          constexpr Real kInf = std::numeric_limits<Real>::infinity();
          walls->apply(model.open_face[d][0] ? -kInf : lo[d], model.open_face[d][1] ? kInf : hi[d],
                       pad, &x[d], &v[d]);
        }
      }
    }
    if (contact && model.put_back_on_face(&x, &v)) ++contacts;
    s->x_next[i] = x;
    s->v_next[i] = v;
  }
  s->step_wall_contacts = contacts;
}

template void integrate<2>(const Model<2>&, const Parallel&, Real, Real, State<2>*);
template void integrate<3>(const Model<3>&, const Parallel&, Real, Real, State<3>*);

}  // namespace sph
