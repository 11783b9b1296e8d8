// Scene -> Model: validation and everything that can be computed once.
#pragma once

#include <cstdint>
#include <memory>
#include <variant>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "server/engine/model.h"
#include "server/engine/scene.h"

namespace sph {

struct CompileOptions {
  // Fluid plus solid particles a scene may have. Past it compile_scene() returns
  // RESOURCE_EXHAUSTED, judged from an estimate made before any particle is sampled.
  int64_t max_particles = 20'000'000;
  // Cells of the background grid a scene may need (4 bytes each).
  int64_t max_grid_cells = int64_t{1} << 27;
};

// Most fluid blocks and obstacles a scene may have.
inline constexpr size_t kMaxFluidBlocks = 256;
inline constexpr size_t kMaxObstacles = 256;
// The largest speed of sound a scene may ask for, m/s (about 300 times water's). Beyond it the
// stiffness, the pressures and the forces overflow double precision long before the step,
// c0 / h, becomes useful, and at 1e150 m/s the step no longer advances the clock at all.
inline constexpr double kMaxSoundSpeed = 1e6;
// The range of fluid.rest_density, kg/m^3 (kg/m^2 in 2D): SI fluids lie well inside it, and
// beyond it products such as rho^2 in the pressure term leave double precision.
inline constexpr double kMinRestDensity = 1e-3;
inline constexpr double kMaxRestDensity = 1e6;
// The largest gravity component, m/s^2 (about 100 000 g).
inline constexpr double kMaxGravity = 1e6;
// Most probes a scene may have, and the longest probe name.
inline constexpr size_t kMaxProbes = 256;
inline constexpr size_t kMaxProbeNameLength = 64;

template <int Dim>
using ModelPtr = std::shared_ptr<const Model<Dim>>;

// A compiled model of either dimension.
using AnyModel = std::variant<ModelPtr<2>, ModelPtr<3>>;

// A scene's size, estimated from its blocks, obstacles, spacing and domain before any particle
// is sampled: what the limits are judged by. Real counts (the sampling) differ by the rounding
// at block edges. Doubles: a hostile scene's estimate may pass any integer type.
struct SceneSize {
  double fluid = 0;       // fluid particles
  double solid = 0;       // solid boundary particles
  double grid_cells = 0;  // cells of the background grid
};

// Checks every field of `scene`. Returns INVALID_ARGUMENT whose message starts with the field
// path (for example "fluid_blocks[1].spacing: must be > 0 and finite, got -0.01"), or
// RESOURCE_EXHAUSTED naming the limit, or OK. When `size` is given and the scene's fields are
// valid (also when the estimate passes a limit), *size is the estimate.
absl::Status validate_scene(const Scene& scene, const CompileOptions& options = {},
                            SceneSize* size = nullptr);

// Validates the scene, then samples its fluid and solid particles and fixes its terms.
absl::StatusOr<AnyModel> compile_scene(const Scene& scene, const CompileOptions& options = {});

// As compile_scene(), for callers that know the dimension (INVALID_ARGUMENT if it differs).
template <int Dim>
absl::StatusOr<ModelPtr<Dim>> compile_scene_as(const Scene& scene,
                                               const CompileOptions& options = {});

}  // namespace sph
