#include "server/engine/state.h"

#include <algorithm>
#include <cmath>

namespace sph {

template <int Dim>
State<Dim> make_initial_state(const Model<Dim>& model) {
  State<Dim> s;
  s.x = model.x0;
  s.v = model.v0;
  s.m = model.m0;
  s.rho = model.rho_init;
  s.id.resize(model.num_fluid());
  for (size_t i = 0; i < s.id.size(); ++i) s.id[i] = static_cast<uint32_t>(i);
  s.last.num_fluid = static_cast<int64_t>(model.num_fluid());
  s.last.num_solid = static_cast<int64_t>(model.num_solid());
  s.last.dt = model.dt_initial;
  // Step 0 already has a speed and an energy when blocks start moving.
  for (size_t i = 0; i < s.x.size(); ++i) {
    const Real v2 = s.v[i].squaredNorm();
    s.last.kinetic_energy += 0.5 * s.m[i] * v2;
    s.last.max_speed = std::max(s.last.max_speed, std::sqrt(v2));
  }
  return s;
}

template State<2> make_initial_state<2>(const Model<2>&);
template State<3> make_initial_state<3>(const Model<3>&);

}  // namespace sph
