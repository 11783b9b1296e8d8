// Scene -> Model: validation and everything that can be computed once.
#pragma once

#include <cstdint>
#include <memory>
#include <utility>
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
  // Cells of a dense background grid (4 bytes each, neighbor_grid.h): a scene whose grid would
  // need more, or more than kDenseCellsPerParticle per particle, gets the sparse layout, whose
  // memory follows the particle count.
  int64_t max_grid_cells = int64_t{1} << 27;
};

// The largest speed of sound a scene may ask for, m/s (about 300 times water's). Beyond it the
// stiffness, the pressures and the forces overflow double precision long before the step,
// c0 / h, becomes useful, and at 1e150 m/s the step no longer advances the clock at all.
inline constexpr double kMaxSoundSpeed = 1e6;
// The largest gravity component, m/s^2 (about 100 000 g).
inline constexpr double kMaxGravity = 1e6;
// The longest probe name.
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
  bool sparse_cells = false;  // the grid's layout (dense_cells_fit())
};

// Checks every field of `scene`: each against the range its visit() gives (scene.h), then the
// rules that join fields and the scene's size. Returns INVALID_ARGUMENT whose message starts with
// the field path (for example "fluid_blocks[1].spacing: must be >= 0 and finite, got -0.01"), or
// RESOURCE_EXHAUSTED naming the limit, or OK. When `size` is given and the scene's fields are
// valid (also when the estimate passes a limit), *size is the estimate.
absl::Status validate_scene(const Scene& scene, const CompileOptions& options = {},
                            SceneSize* size = nullptr);

// A scene validate_scene() accepted, with its size estimate: compile_scene() takes it without
// validating it again.
class ValidScene {
 public:
  const Scene& scene() const { return scene_; }
  const SceneSize& size() const { return size_; }
  const CompileOptions& options() const { return options_; }

 private:
  friend absl::StatusOr<ValidScene> validate(Scene scene, const CompileOptions& options);
  ValidScene(Scene scene, SceneSize size, CompileOptions options)
      : scene_(std::move(scene)), size_(size), options_(options) {}
  Scene scene_;
  SceneSize size_;
  CompileOptions options_;
};

// validate_scene(), keeping the scene and its estimate for compile_scene().
absl::StatusOr<ValidScene> validate(Scene scene, const CompileOptions& options = {});

// Samples a valid scene's fluid and solid particles and fixes its terms. INVALID_ARGUMENT for a
// fluid block that holds no particle (found only by sampling).
absl::StatusOr<AnyModel> compile_scene(const ValidScene& scene);

// Validates the scene, then compiles it.
absl::StatusOr<AnyModel> compile_scene(const Scene& scene, const CompileOptions& options = {});

// As compile_scene(), for callers that know the dimension (INVALID_ARGUMENT if it differs).
template <int Dim>
absl::StatusOr<ModelPtr<Dim>> compile_scene_as(const Scene& scene,
                                               const CompileOptions& options = {});

}  // namespace sph
