#include "server/engine/pressure.h"

namespace sph {

template <int Dim>
void compute_pressure(const Model<Dim>& model, const Parallel& par, State<Dim>* s) {
  const int64_t n = static_cast<int64_t>(s->num_fluid());
  s->p.resize(n);
  s->p_over_rho2.resize(n);
  std::visit(
      [&](const auto& eos) {
#pragma omp parallel for num_threads(par.threads) schedule(static)
        for (int64_t i = 0; i < n; ++i) {
          const Real rho = s->rho[i];
          const Real p = eos.pressure(rho);
          s->p[i] = p;
          s->p_over_rho2[i] = p / (rho * rho);
        }
      },
      model.eos);
}

template void compute_pressure<2>(const Model<2>&, const Parallel&, State<2>*);
template void compute_pressure<3>(const Model<3>&, const Parallel&, State<3>*);

}  // namespace sph
