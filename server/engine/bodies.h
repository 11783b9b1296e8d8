// Moving bodies: solids whose surface particles move with them (Scene.bodies).
//
// A body's surface is sampled once, at compile time, in its own frame: layers of solid particles
// inside its surface at the scene's solid spacing, weighted as the static solids are
// (lattice_mass, or Akinci's weights among the body's own particles). A scene without bodies
// never calls anything here (Model::terms.bodies), so it runs exactly the code it ran before.
// With bodies, each stage of the step is followed by the bodies' own pass, which adds what the
// body particles contribute, with the same pair terms as the static solids:
//   neighbours  prepare_bodies: each body particle's world offset and velocity from its body's
//               pose; each fluid particle's body neighbours (within h), found through a grid of
//               cell size h fixed in each body's frame (no per-step sort of body particles)
//   density     add_body_density: rho_i += sum_b psi_b W_ib (summation density)
//   forces      add_body_forces: a_i += -sum_b psi_b max(0, 2 p_i / rho_i^2) grad W_ib (the
//               mirrored pressure of the static solids), plus the viscosity term against the
//               body particle's velocity with no-slip walls; the reaction of every pair, summed
//               in a fixed order, is the fluid's force and torque on the body (exact momentum
//               balance)
//   time step   the fastest body particle's speed enters the acoustic criterion
//   integrate   advance_bodies: kinematic bodies follow their motion; dynamic ones take a
//               symplectic Euler step (v += dt (F / M + g), x += dt v; omega from the torque with
//               the world inertia; the orientation as an angle in 2D, a unit quaternion in 3D),
//               then are put back out of the walls (their surface never passes a wall face).
//               The fluid's contact rule puts a particle that entered a body by at most half a
//               spacing back on its surface, removing its velocity into the body relative to
//               the body's surface, and gives that momentum to the body (apply_body_contacts)
//   check       the monitor's WALL_PENETRATION for a fluid particle deeper inside (body_at)
#pragma once

#include <vector>

#include "absl/status/status.h"
#include "server/engine/model.h"
#include "server/engine/parallel.h"
#include "server/engine/state.h"

namespace sph {

// Compiles Scene.bodies into model->bodies and model->body_particles (`layers` solid layers at
// the scene's particle spacing); sets terms.bodies. Returns INVALID_ARGUMENT naming the field for
// what the rest of the scene does not allow with bodies.
template <int Dim>
absl::Status compile_bodies(const Scene& scene, int layers, Model<Dim>* model);

// The bodies' states at t = 0.
template <int Dim>
std::vector<BodyState<Dim>> initial_body_states(const Model<Dim>& model);

// Whether `x` is inside a body at its initial pose, its surface grown by `grow` (fluid sampling
// leaves such points out).
template <int Dim>
bool inside_initial_body(const Model<Dim>& model, const Vec<Dim>& x, Real grow);

template <int Dim>
void prepare_bodies(const Model<Dim>& model, const Parallel& par, State<Dim>* state);
template <int Dim>
void add_body_density(const Model<Dim>& model, const Parallel& par, State<Dim>* state);
template <int Dim>
void add_body_forces(const Model<Dim>& model, const Parallel& par, State<Dim>* state);
// The bodies' states at state->time + dt into state->bodies_next.
template <int Dim>
void advance_bodies(const Model<Dim>& model, Real dt, State<Dim>* state);

// The bodies' contact rule over the proposed fluid state (after integrate(), before the monitor),
// Model::put_back_on_face's for moving solids: a fluid particle inside a body (at its proposed
// pose) by at most model.solid_margin is put on the nearest surface point and loses the part of
// its velocity, relative to the surface's, that points into the body, particle by particle in
// the state's order; the momentum each particle so
// loses goes to the dynamic body it touched (an impulse at the surface point), so fluid + bodies
// keep their momentum. Adds the particles it moved to state->step_wall_contacts.
template <int Dim>
void apply_body_contacts(const Model<Dim>& model, const Parallel& par, State<Dim>* state);

// The body `x` is deeper inside than model.solid_margin (-1: none), and how deep, m.
struct BodyAt {
  int body = -1;
  Real depth = 0;
};
template <int Dim>
BodyAt body_at(const Model<Dim>& model, const std::vector<BodyState<Dim>>& bodies,
               const Vec<Dim>& x);

// The bodies' states as a checkpoint stores them: one row of body_state_components() doubles per
// body, in scene order: centre (D), orientation (2D: the angle; 3D: the quaternion x, y, z, w),
// velocity (D), angular velocity (2D: z; 3D: x, y, z), the last step's force (D) and torque
// (2D: z; 3D: x, y, z).
template <int Dim>
constexpr int body_state_components() {
  return Dim == 2 ? 9 : 19;
}
template <int Dim>
std::vector<Real> pack_body_states(const std::vector<BodyState<Dim>>& bodies);
// The inverse, checked against the model: INVALID_ARGUMENT naming what is wrong (the count, a
// value that is not finite, a quaternion that is not a unit one).
template <int Dim>
absl::Status unpack_body_states(const Model<Dim>& model, const std::vector<Real>& values,
                                std::vector<BodyState<Dim>>* bodies);

// Fluid + bodies' linear momentum (kg m/s; per metre in 2D): for the conservation tests.
template <int Dim>
Vec<Dim> total_momentum_with_bodies(const Model<Dim>& model, const State<Dim>& state);

}  // namespace sph
