// scene_convert: sph.v1.Scene <-> sph::Scene and the JSON scene format. Every example scene
// survives both round trips field by field; a minimal JSON scene gets every documented default
// and compiles; enum names, explicit zero gravity and explicit zero reflect_damping are kept;
// errors this layer owns carry INVALID_ARGUMENT and the field path, while wrong values pass
// through to the engine's own validation.

#include "server/service/scene_convert.h"

#include <gtest/gtest.h>

#include <cmath>
#include <functional>
#include <limits>
#include <string>
#include <utility>
#include <vector>

#include "absl/status/status.h"
#include "absl/strings/match.h"
#include "server/engine/compile_scene.h"
#include "server/scenes/example_scenes.h"

namespace sph::service {
namespace {

// --- Field-by-field equality of sph::Scene, exact (a round trip must not lose a bit). ---

// Equal as doubles, counting NaN == NaN so that passed-through NaNs compare.
bool same(double a, double b) { return a == b || (std::isnan(a) && std::isnan(b)); }

void ExpectVecEq(const std::string& path, const Vec3& a, const Vec3& b) {
  EXPECT_TRUE(same(a.x, b.x)) << path << ".x: " << a.x << " vs " << b.x;
  EXPECT_TRUE(same(a.y, b.y)) << path << ".y: " << a.y << " vs " << b.y;
  EXPECT_TRUE(same(a.z, b.z)) << path << ".z: " << a.z << " vs " << b.z;
}

void ExpectBoxEq(const std::string& path, const Box& a, const Box& b) {
  ExpectVecEq(path + ".lo", a.lo, b.lo);
  ExpectVecEq(path + ".hi", a.hi, b.hi);
}

#define EXPECT_FIELD_EQ(field) \
  EXPECT_TRUE(same(a.field, b.field)) << #field << ": " << a.field << " vs " << b.field
#define EXPECT_ENUM_EQ(field) \
  EXPECT_EQ(static_cast<int>(a.field), static_cast<int>(b.field)) << #field
#define EXPECT_FLAG_EQ(field) EXPECT_EQ(a.field, b.field) << #field

void ExpectSceneEq(const Scene& a, const Scene& b) {
  EXPECT_FLAG_EQ(dimension);
  ExpectBoxEq("domain", a.domain, b.domain);
  for (int d = 0; d < 3; ++d) EXPECT_EQ(a.periodic[d], b.periodic[d]) << "periodic[" << d << "]";
  EXPECT_FIELD_EQ(particle_spacing);
  EXPECT_FIELD_EQ(support_factor);
  EXPECT_ENUM_EQ(kernel);
  ExpectVecEq("gravity", a.gravity, b.gravity);
  EXPECT_FIELD_EQ(gravity_ramp_time);

  EXPECT_FIELD_EQ(fluid.rest_density);
  EXPECT_ENUM_EQ(fluid.eos);
  EXPECT_FIELD_EQ(fluid.gamma);
  EXPECT_FIELD_EQ(fluid.tait_stiffness);
  EXPECT_FIELD_EQ(fluid.sound_speed);
  EXPECT_FIELD_EQ(fluid.linear_stiffness);
  EXPECT_FLAG_EQ(fluid.clamp_negative_pressure);
  EXPECT_ENUM_EQ(fluid.viscosity);
  EXPECT_FIELD_EQ(fluid.kinematic_viscosity);
  EXPECT_FIELD_EQ(fluid.alpha);
  EXPECT_FIELD_EQ(fluid.beta);
  EXPECT_ENUM_EQ(fluid.density);
  EXPECT_FIELD_EQ(fluid.density_diffusion);
  EXPECT_FIELD_EQ(fluid.particle_shifting);

  EXPECT_ENUM_EQ(time_step.mode);
  EXPECT_FIELD_EQ(time_step.dt);
  EXPECT_FIELD_EQ(time_step.cfl);
  EXPECT_FIELD_EQ(time_step.force_factor);
  EXPECT_FIELD_EQ(time_step.viscous_factor);
  EXPECT_FIELD_EQ(time_step.dt_min);

  EXPECT_ENUM_EQ(boundary.walls);
  EXPECT_ENUM_EQ(boundary.solid_model);
  EXPECT_FLAG_EQ(boundary.layers);
  EXPECT_FIELD_EQ(boundary.reflect_damping);
  EXPECT_FLAG_EQ(boundary.no_slip);

  EXPECT_FIELD_EQ(monitor.max_compression);

  ASSERT_EQ(a.fluid_blocks.size(), b.fluid_blocks.size()) << "fluid_blocks";
  for (size_t i = 0; i < a.fluid_blocks.size(); ++i) {
    const FluidBlock& x = a.fluid_blocks[i];
    const FluidBlock& y = b.fluid_blocks[i];
    const std::string p = "fluid_blocks[" + std::to_string(i) + "]";
    EXPECT_EQ(static_cast<int>(x.shape), static_cast<int>(y.shape)) << p << ".shape";
    ExpectBoxEq(p + ".box", x.box, y.box);
    ExpectVecEq(p + ".center", x.center, y.center);
    EXPECT_TRUE(same(x.radius, y.radius)) << p << ".radius";
    ExpectVecEq(p + ".velocity", x.velocity, y.velocity);
    for (int k = 0; k < 9; ++k) {
      EXPECT_TRUE(same(x.velocity_gradient[k], y.velocity_gradient[k]))
          << p << ".velocity_gradient[" << k << "]";
    }
    EXPECT_TRUE(same(x.spacing, y.spacing)) << p << ".spacing";
    EXPECT_EQ(x.hydrostatic, y.hydrostatic) << p << ".hydrostatic";
    EXPECT_EQ(x.taylor_green_speed, y.taylor_green_speed) << p << ".taylor_green_speed";
    EXPECT_EQ(x.taylor_green_wavelength, y.taylor_green_wavelength)
        << p << ".taylor_green_wavelength";
  }
  ASSERT_EQ(a.obstacles.size(), b.obstacles.size()) << "obstacles";
  for (size_t i = 0; i < a.obstacles.size(); ++i) {
    ExpectBoxEq("obstacles[" + std::to_string(i) + "].box", a.obstacles[i].box, b.obstacles[i].box);
  }
  ASSERT_EQ(a.probes.size(), b.probes.size()) << "probes";
  for (size_t i = 0; i < a.probes.size(); ++i) {
    const std::string p = "probes[" + std::to_string(i) + "]";
    EXPECT_EQ(a.probes[i].name, b.probes[i].name) << p << ".name";
    EXPECT_EQ(static_cast<int>(a.probes[i].kind), static_cast<int>(b.probes[i].kind)) << p;
    ExpectVecEq(p + ".point", a.probes[i].point, b.probes[i].point);
    ExpectVecEq(p + ".direction", a.probes[i].direction, b.probes[i].direction);
  }
  EXPECT_FLAG_EQ(probe_every_steps);
}

#undef EXPECT_FIELD_EQ
#undef EXPECT_ENUM_EQ
#undef EXPECT_FLAG_EQ

// A valid 3D scene with every field away from its default (or at a default-looking value that a
// careless conversion would replace: reflect_damping 0, zero-spacing block), so that the round
// trips exercise every field.
Scene EverythingScene() {
  Scene s;
  s.dimension = 3;
  s.domain = {{0, 0, 0}, {1, 1, 1}};
  s.periodic = {true, false, false};
  s.particle_spacing = 0.05;
  s.support_factor = 2.5;
  s.kernel = KernelKind::kWendlandC2;
  s.gravity = {0.1, -3, 0.2};
  s.gravity_ramp_time = 0.5;
  s.fluid.rest_density = 998.2;
  s.fluid.eos = EosKind::kLinear;
  s.fluid.gamma = 3;
  s.fluid.linear_stiffness = 400;
  s.fluid.clamp_negative_pressure = false;
  s.fluid.viscosity = ViscosityKind::kLaminar;
  s.fluid.kinematic_viscosity = 1e-3;
  s.fluid.density = DensityMethod::kContinuity;
  s.fluid.density_diffusion = 0.05;
  s.fluid.particle_shifting = 1.5;
  s.time_step.mode = TimeStepMode::kFixed;
  s.time_step.dt = 1e-4;
  s.time_step.cfl = 0.3;
  s.time_step.force_factor = 0.2;
  s.time_step.viscous_factor = 0.1;
  s.time_step.dt_min = 1e-7;
  s.boundary.walls = WallKind::kSolidParticles;
  s.boundary.solid_model = SolidModel::kAkinci;
  s.boundary.layers = 2;
  s.boundary.reflect_damping = 0;
  s.boundary.no_slip = true;
  s.monitor.max_compression = 0.2;
  FluidBlock box;
  box.box = {{0.2, 0.2, 0.2}, {0.5, 0.5, 0.5}};
  box.velocity = {1, 0, -0.5};
  box.velocity_gradient = {0, 0.1, 0, -0.1, 0, 0, 0, 0, 0.3};
  box.spacing = 0.04;
  // hydrostatic stays false: it cannot go with the gravity ramp above (the hydrostatic tank
  // example covers its round trip).
  box.taylor_green_speed = 0.5;
  box.taylor_green_wavelength = 0.4;
  s.fluid_blocks.push_back(box);
  FluidBlock ball;
  ball.shape = FluidShape::kSphere;
  ball.center = {0.7, 0.7, 0.7};
  ball.radius = 0.15;
  s.fluid_blocks.push_back(ball);
  s.obstacles.push_back({{{0.6, 0.1, 0.1}, {0.8, 0.3, 0.3}}});
  s.probes.push_back({"p.bottom-1", ProbeKind::kPressure, {0.5, 0.1, 0.5}, {1, 0, 0}});
  s.probes.push_back({"front_xz", ProbeKind::kFront, {}, {1, 0, -2}});
  s.probes.push_back({"KE", ProbeKind::kKineticEnergy, {}, {1, 0, 0}});
  s.probes.push_back({"max", ProbeKind::kMaxDensityError, {}, {1, 0, 0}});
  s.probes.push_back({"mean", ProbeKind::kMeanDensityError, {}, {1, 0, 0}});
  s.probe_every_steps = 7;
  return s;
}

// The 2D dam break with a probe of every kind (water height needs an "up" off periodic axes,
// which the everything scene's gravity is not).
Scene ProbedDamBreak() {
  Scene s = scenes::dam_break_2d();
  s.probes.push_back({"front", ProbeKind::kFront, {}, {1, 0, 0}});
  s.probes.push_back({"height", ProbeKind::kWaterHeight, {0.1, 1, 0}, {1, 0, 0}});
  s.probes.push_back({"p_wall", ProbeKind::kPressure, {0.02, 0.1, 0}, {0, 1, 0}});
  s.probes.push_back({"ke", ProbeKind::kKineticEnergy, {}, {1, 0, 0}});
  return s;
}

std::vector<std::pair<std::string, Scene>> AllScenes() {
  return {
      {"lecture_demo", scenes::lecture_demo()},
      {"dam_break_2d", scenes::dam_break_2d()},
      {"dam_break_3d", scenes::dam_break_3d()},
      {"hydrostatic_tank_2d", scenes::hydrostatic_tank_2d()},
      {"benchmark_dam_break_2d", scenes::benchmark_dam_break_2d(0.005)},
      {"benchmark_dam_break_3d", scenes::benchmark_dam_break_3d(0.02)},
      {"everything", EverythingScene()},
      {"probed_dam_break", ProbedDamBreak()},
  };
}

::testing::AssertionResult IsInvalidArgumentAt(const absl::Status& status,
                                               const std::string& prefix) {
  if (status.code() != absl::StatusCode::kInvalidArgument) {
    return ::testing::AssertionFailure() << "expected INVALID_ARGUMENT, got " << status;
  }
  if (!absl::StartsWith(status.message(), prefix)) {
    return ::testing::AssertionFailure()
           << "message \"" << status.message() << "\" does not start with \"" << prefix << "\"";
  }
  return ::testing::AssertionSuccess();
}

TEST(SceneConvertTest, TestScenesAreValid) {
  // The round trip is promised for valid scenes; make sure these are.
  for (const auto& [name, scene] : AllScenes()) {
    EXPECT_TRUE(validate_scene(scene).ok()) << name << ": " << validate_scene(scene);
  }
}

TEST(SceneConvertTest, ProtoRoundTripKeepsEveryField) {
  for (const auto& [name, scene] : AllScenes()) {
    SCOPED_TRACE(name);
    const v1::Scene proto = scene_to_proto(scene);
    absl::StatusOr<Scene> back = scene_from_proto(proto);
    ASSERT_TRUE(back.ok()) << back.status();
    ExpectSceneEq(*back, scene);
  }
}

TEST(SceneConvertTest, JsonRoundTripKeepsEveryField) {
  for (const auto& [name, scene] : AllScenes()) {
    SCOPED_TRACE(name);
    const std::string json = scene_to_json(scene);
    absl::StatusOr<Scene> back = scene_from_json(json);
    ASSERT_TRUE(back.ok()) << back.status() << "\n" << json;
    ExpectSceneEq(*back, scene);
  }
}

// Found by scene_proto_fuzzer: protobuf's JSON parser reads "-0" as 0, so a file written with a
// negative zero read back as another scene, and a second write differed from the first.
TEST(SceneConvertTest, NegativeZerosSurviveTheJsonRoundTrip) {
  Scene scene = scenes::dam_break_2d();
  scene.fluid_blocks[0].velocity_gradient[8] = -0.0;
  scene.fluid_blocks[0].velocity = {-0.0, 0, -0.0};
  scene.domain.lo.x = -0.0;
  const std::string json = scene_to_json(scene);
  EXPECT_EQ(json.find("-0,"), std::string::npos) << json;
  absl::StatusOr<Scene> back = scene_from_json(json);
  ASSERT_TRUE(back.ok()) << back.status();
  EXPECT_EQ(scene_to_json(*back), json);
  ExpectSceneEq(*back, scene);  // -0 == 0
}

TEST(SceneConvertTest, ToProtoWritesEveryFieldExplicitly) {
  const Scene scene = scenes::dam_break_2d();
  const v1::Scene p = scene_to_proto(scene);
  EXPECT_TRUE(p.has_domain());
  EXPECT_TRUE(p.has_gravity());
  EXPECT_DOUBLE_EQ(p.gravity().y(), -9.81);
  EXPECT_EQ(p.periodic_size(), 3);
  EXPECT_EQ(p.kernel(), v1::KERNEL_CUBIC_SPLINE);
  EXPECT_EQ(p.fluid().eos(), v1::EQUATION_OF_STATE_TAIT);
  EXPECT_EQ(p.fluid().viscosity(), v1::VISCOSITY_ARTIFICIAL);
  EXPECT_EQ(p.time_step().mode(), v1::TIME_STEP_MODE_ADAPTIVE);
  EXPECT_EQ(p.boundary().walls(), v1::WALL_KIND_SOLID_PARTICLES);
  EXPECT_EQ(p.boundary().solid_model(), v1::SOLID_MODEL_REST_DENSITY);
  EXPECT_TRUE(p.boundary().has_reflect_damping());
  EXPECT_DOUBLE_EQ(p.boundary().reflect_damping(), 0.3);
  EXPECT_DOUBLE_EQ(p.fluid().rest_density(), 1000);
  EXPECT_FALSE(p.fluid().allow_negative_pressure());
  ASSERT_EQ(p.fluid_blocks_size(), 1);
  EXPECT_EQ(p.fluid_blocks(0).shape(), v1::FLUID_SHAPE_BOX);
  EXPECT_EQ(p.fluid_blocks(0).velocity_gradient_size(), 0);  // uniform: written empty

  Scene zero = EverythingScene();
  zero.boundary.reflect_damping = 0;
  zero.gravity = {0, 0, 0};
  const v1::Scene pz = scene_to_proto(zero);
  EXPECT_TRUE(pz.boundary().has_reflect_damping());
  EXPECT_TRUE(pz.has_gravity());
  EXPECT_EQ(pz.fluid_blocks(0).velocity_gradient_size(), 9);
  EXPECT_TRUE(pz.fluid().allow_negative_pressure());
}

TEST(SceneConvertTest, ToJsonUsesProtoFieldNamesAndTwoSpaceIndent) {
  const std::string json = scene_to_json(scenes::lecture_demo());
  EXPECT_TRUE(absl::StartsWith(json, "{\n  \"")) << json;
  EXPECT_NE(json.find("\n  \"particle_spacing\": 0.1"), std::string::npos) << json;
  EXPECT_NE(json.find("\"reflect_damping\": 0.3"), std::string::npos) << json;
  EXPECT_NE(json.find("\"fluid_blocks\""), std::string::npos) << json;
  EXPECT_NE(json.find("\"VISCOSITY_LAMINAR\""), std::string::npos) << json;
  EXPECT_NE(json.find("\n  \"boundary\": {\n    \"walls\": \"WALL_KIND_REFLECT\",\n"),
            std::string::npos)
      << json;
  EXPECT_NE(json.find("\n  \"obstacles\": [],\n  \"probes\": [],\n"), std::string::npos) << json;
  // int64 fields are strings in the JSON mapping.
  EXPECT_NE(json.find("\n  \"probe_every_steps\": \"1\"\n}"), std::string::npos) << json;
  EXPECT_EQ(json.find("particleSpacing"), std::string::npos) << json;
  EXPECT_EQ(json.find("fluidBlocks"), std::string::npos) << json;

  // Non-finite values (not valid, but passed through) are printed as the JSON mapping's strings
  // and read back.
  Scene odd = scenes::lecture_demo();
  odd.fluid.gamma = std::numeric_limits<double>::quiet_NaN();
  odd.fluid.sound_speed = std::numeric_limits<double>::infinity();
  const std::string odd_json = scene_to_json(odd);
  EXPECT_NE(odd_json.find("\"gamma\": \"NaN\""), std::string::npos) << odd_json;
  absl::StatusOr<Scene> back = scene_from_json(odd_json);
  ASSERT_TRUE(back.ok()) << back.status();
  ExpectSceneEq(*back, odd);
}

// Only dimension, domain, particle_spacing, fluid.sound_speed and one block; camelCase and
// snake_case names mixed, as the JSON mapping allows.
constexpr char kMinimalJson[] = R"({
  "dimension": 2,
  "domain": {"lo": {"x": 0, "y": 0}, "hi": {"x": 1, "y": 1}},
  "particleSpacing": 0.02,
  "fluid": {"sound_speed": 20},
  "fluid_blocks": [{"box": {"lo": {}, "hi": {"x": 0.5, "y": 0.5}}}]
})";

TEST(SceneConvertTest, MinimalJsonGetsEveryDocumentedDefault) {
  absl::StatusOr<Scene> s = scene_from_json(kMinimalJson);
  ASSERT_TRUE(s.ok()) << s.status();

  // The defaults as scene.proto documents them, spelled out (not taken from sph::Scene{}).
  EXPECT_EQ(s->dimension, 2);
  EXPECT_EQ(s->domain.hi.x, 1);
  EXPECT_EQ(s->domain.hi.y, 1);
  EXPECT_EQ(s->periodic[0] || s->periodic[1] || s->periodic[2], false);
  EXPECT_EQ(s->particle_spacing, 0.02);
  EXPECT_EQ(s->support_factor, 2.0);
  EXPECT_EQ(s->kernel, KernelKind::kCubicSpline);
  EXPECT_EQ(s->gravity.x, 0);
  EXPECT_EQ(s->gravity.y, -9.81);
  EXPECT_EQ(s->gravity.z, 0);
  EXPECT_EQ(s->gravity_ramp_time, 0);
  EXPECT_EQ(s->fluid.rest_density, 1000);
  EXPECT_EQ(s->fluid.eos, EosKind::kTait);
  EXPECT_EQ(s->fluid.gamma, 7);
  EXPECT_EQ(s->fluid.tait_stiffness, 0);
  EXPECT_EQ(s->fluid.sound_speed, 20);
  EXPECT_EQ(s->fluid.linear_stiffness, 0);
  EXPECT_TRUE(s->fluid.clamp_negative_pressure);
  EXPECT_EQ(s->fluid.viscosity, ViscosityKind::kNone);
  EXPECT_EQ(s->time_step.mode, TimeStepMode::kAdaptive);
  EXPECT_EQ(s->time_step.dt, 0);
  EXPECT_EQ(s->time_step.cfl, 0.4);
  EXPECT_EQ(s->time_step.force_factor, 0.25);
  EXPECT_EQ(s->time_step.viscous_factor, 0.125);
  EXPECT_EQ(s->time_step.dt_min, 0);
  EXPECT_EQ(s->boundary.walls, WallKind::kSolidParticles);
  EXPECT_EQ(s->boundary.solid_model, SolidModel::kRestDensity);
  EXPECT_EQ(s->boundary.layers, 0);
  EXPECT_EQ(s->boundary.reflect_damping, 0.3);
  EXPECT_FALSE(s->boundary.no_slip);
  EXPECT_EQ(s->monitor.max_compression, 0.5);
  ASSERT_EQ(s->fluid_blocks.size(), 1u);
  EXPECT_EQ(s->fluid_blocks[0].shape, FluidShape::kBox);
  EXPECT_EQ(s->fluid_blocks[0].box.hi.x, 0.5);
  EXPECT_EQ(s->fluid_blocks[0].spacing, 0);  // 0 = the scene's particle_spacing
  EXPECT_FALSE(s->fluid_blocks[0].hydrostatic);
  for (double g : s->fluid_blocks[0].velocity_gradient) EXPECT_EQ(g, 0);
  EXPECT_TRUE(s->obstacles.empty());

  // And the engine's own defaults agree with the proto's, field by field.
  Scene expected;
  expected.dimension = 2;
  expected.domain = {{0, 0, 0}, {1, 1, 0}};
  expected.particle_spacing = 0.02;
  expected.fluid.sound_speed = 20;
  FluidBlock block;
  block.box = {{0, 0, 0}, {0.5, 0.5, 0}};
  expected.fluid_blocks.push_back(block);
  ExpectSceneEq(*s, expected);

  absl::StatusOr<AnyModel> model = compile_scene(*s);
  EXPECT_TRUE(model.ok()) << model.status();
}

TEST(SceneConvertTest, ExplicitZeroGravityIsKept) {
  for (const char* gravity : {R"("gravity": {})", R"("gravity": {"x": 0, "y": 0, "z": 0})"}) {
    SCOPED_TRACE(gravity);
    const std::string json = std::string(R"({"dimension": 2, )") + gravity +
                             R"(, "domain": {"hi": {"x": 1, "y": 1}}, "particle_spacing": 0.05,
                                "fluid": {"sound_speed": 20},
                                "fluid_blocks": [{"box": {"hi": {"x": 0.5, "y": 0.5}}}]})";
    absl::StatusOr<Scene> s = scene_from_json(json);
    ASSERT_TRUE(s.ok()) << s.status();
    EXPECT_EQ(s->gravity.x, 0);
    EXPECT_EQ(s->gravity.y, 0);
    EXPECT_EQ(s->gravity.z, 0);
  }
  v1::Scene p = scene_to_proto(scenes::dam_break_2d());
  p.mutable_gravity()->Clear();  // set, all zero
  absl::StatusOr<Scene> s = scene_from_proto(p);
  ASSERT_TRUE(s.ok()) << s.status();
  EXPECT_EQ(s->gravity.y, 0);
  p.clear_gravity();  // unset
  s = scene_from_proto(p);
  ASSERT_TRUE(s.ok()) << s.status();
  EXPECT_EQ(s->gravity.y, -9.81);
}

TEST(SceneConvertTest, ExplicitZeroReflectDampingIsKept) {
  v1::Scene p = scene_to_proto(scenes::lecture_demo());
  p.mutable_boundary()->set_reflect_damping(0);
  absl::StatusOr<Scene> s = scene_from_proto(p);
  ASSERT_TRUE(s.ok()) << s.status();
  EXPECT_EQ(s->boundary.reflect_damping, 0);
  p.mutable_boundary()->clear_reflect_damping();
  s = scene_from_proto(p);
  ASSERT_TRUE(s.ok()) << s.status();
  EXPECT_EQ(s->boundary.reflect_damping, 0.3);
}

TEST(SceneConvertTest, EnumNamesInJsonMapToEngineEnums) {
  absl::StatusOr<Scene> s = scene_from_json(R"({
    "dimension": 3,
    "domain": {"hi": {"x": 1, "y": 1, "z": 1}},
    "particle_spacing": 0.05,
    "kernel": "KERNEL_WENDLAND_C2",
    "fluid": {"eos": "EQUATION_OF_STATE_LINEAR", "linear_stiffness": 400,
              "viscosity": "VISCOSITY_LAMINAR", "kinematic_viscosity": 0.001},
    "time_step": {"mode": "TIME_STEP_MODE_FIXED", "dt": 0.0001},
    "boundary": {"walls": "WALL_KIND_REFLECT", "solid_model": "SOLID_MODEL_AKINCI"},
    "fluid_blocks": [{"shape": "FLUID_SHAPE_SPHERE", "center": {"x": 0.5, "y": 0.5, "z": 0.5},
                      "radius": 0.2},
                     {"shape": "FLUID_SHAPE_UNSPECIFIED", "box": {"hi": {"x": 0.2, "y": 0.2,
                      "z": 0.2}}}]
  })");
  ASSERT_TRUE(s.ok()) << s.status();
  EXPECT_EQ(s->kernel, KernelKind::kWendlandC2);
  EXPECT_EQ(s->fluid.eos, EosKind::kLinear);
  EXPECT_EQ(s->fluid.viscosity, ViscosityKind::kLaminar);
  EXPECT_EQ(s->time_step.mode, TimeStepMode::kFixed);
  EXPECT_EQ(s->boundary.walls, WallKind::kReflect);
  EXPECT_EQ(s->boundary.solid_model, SolidModel::kAkinci);
  ASSERT_EQ(s->fluid_blocks.size(), 2u);
  EXPECT_EQ(s->fluid_blocks[0].shape, FluidShape::kSphere);
  EXPECT_EQ(s->fluid_blocks[1].shape, FluidShape::kBox);
  EXPECT_TRUE(validate_scene(*s).ok()) << validate_scene(*s);

  // The other names of each enum, including the explicit UNSPECIFIED ones.
  s = scene_from_json(R"({"dimension": 2, "domain": {}, "kernel": "KERNEL_CUBIC_SPLINE",
    "fluid": {"eos": "EQUATION_OF_STATE_UNSPECIFIED", "viscosity": "VISCOSITY_ARTIFICIAL"},
    "time_step": {"mode": "TIME_STEP_MODE_UNSPECIFIED"},
    "boundary": {"walls": "WALL_KIND_UNSPECIFIED", "solid_model": "SOLID_MODEL_REST_DENSITY"},
    "fluid_blocks": [{"shape": "FLUID_SHAPE_BOX"}]})");
  ASSERT_TRUE(s.ok()) << s.status();
  EXPECT_EQ(s->kernel, KernelKind::kCubicSpline);
  EXPECT_EQ(s->fluid.eos, EosKind::kTait);
  EXPECT_EQ(s->fluid.viscosity, ViscosityKind::kArtificial);
  EXPECT_EQ(s->time_step.mode, TimeStepMode::kAdaptive);
  EXPECT_EQ(s->boundary.walls, WallKind::kSolidParticles);
  EXPECT_EQ(s->boundary.solid_model, SolidModel::kRestDensity);
  EXPECT_EQ(s->fluid_blocks[0].shape, FluidShape::kBox);
}

TEST(SceneConvertTest, ProbeDefaults) {
  // probe_every_steps 0 is 1; an unset direction is +x; an unset kind stays unset and the
  // engine refuses it naming the field.
  absl::StatusOr<Scene> s = scene_from_json(R"({
    "dimension": 2,
    "domain": {"lo": {}, "hi": {"x": 1, "y": 1}},
    "particle_spacing": 0.05,
    "fluid": {"sound_speed": 20},
    "fluid_blocks": [{"box": {"lo": {}, "hi": {"x": 0.5, "y": 0.5}}}],
    "probes": [{"name": "f", "kind": "PROBE_KIND_FRONT"},
               {"name": "h", "kind": "PROBE_KIND_WATER_HEIGHT", "point": {"x": 0.25}},
               {"name": "z", "kind": "PROBE_KIND_FRONT", "direction": {}}]
  })");
  ASSERT_TRUE(s.ok()) << s.status();
  EXPECT_EQ(s->probe_every_steps, 1);
  ASSERT_EQ(s->probes.size(), 3u);
  EXPECT_EQ(s->probes[0].kind, ProbeKind::kFront);
  EXPECT_EQ(s->probes[0].direction.x, 1);
  EXPECT_EQ(s->probes[1].point.x, 0.25);
  EXPECT_EQ(s->probes[2].direction.x, 0) << "a set all-zero direction is kept";
  EXPECT_TRUE(IsInvalidArgumentAt(validate_scene(*s), "probes[2].direction: must be non-zero"));
  s->probes.pop_back();
  EXPECT_TRUE(validate_scene(*s).ok()) << validate_scene(*s);

  v1::Scene p = scene_to_proto(*s);
  p.mutable_probes(0)->set_kind(v1::PROBE_KIND_UNSPECIFIED);
  absl::StatusOr<Scene> unset = scene_from_proto(p);
  ASSERT_TRUE(unset.ok()) << unset.status();
  EXPECT_TRUE(IsInvalidArgumentAt(validate_scene(*unset), "probes[0].kind: must be set"));
}

TEST(SceneConvertTest, RepeatedFieldsOfShortLength) {
  v1::Scene p = scene_to_proto(EverythingScene());
  p.clear_periodic();
  p.add_periodic(false);
  p.add_periodic(true);  // z missing -> false
  p.mutable_fluid_blocks(0)->clear_velocity_gradient();
  absl::StatusOr<Scene> s = scene_from_proto(p);
  ASSERT_TRUE(s.ok()) << s.status();
  EXPECT_FALSE(s->periodic[0]);
  EXPECT_TRUE(s->periodic[1]);
  EXPECT_FALSE(s->periodic[2]);
  for (double g : s->fluid_blocks[0].velocity_gradient) EXPECT_EQ(g, 0);
}

TEST(SceneConvertTest, ErrorsOfThisLayerNameTheProtoField) {
  struct Case {
    std::string prefix;
    std::function<void(v1::Scene*)> mutate;
  };
  const std::vector<Case> cases = {
      {"domain: required", [](v1::Scene* p) { p->clear_domain(); }},
      {"kernel: unknown value 17", [](v1::Scene* p) { p->set_kernel(v1::Kernel(17)); }},
      {"fluid.eos: unknown value 3",
       [](v1::Scene* p) { p->mutable_fluid()->set_eos(v1::EquationOfState(3)); }},
      {"fluid.viscosity: unknown value 17",
       [](v1::Scene* p) { p->mutable_fluid()->set_viscosity(v1::Viscosity(17)); }},
      {"fluid.viscosity: unknown value -1",
       [](v1::Scene* p) { p->mutable_fluid()->set_viscosity(v1::Viscosity(-1)); }},
      {"time_step.mode: unknown value 9",
       [](v1::Scene* p) { p->mutable_time_step()->set_mode(v1::TimeStepMode(9)); }},
      {"boundary.walls: unknown value 3",
       [](v1::Scene* p) { p->mutable_boundary()->set_walls(v1::WallKind(3)); }},
      {"boundary.solid_model: unknown value 5",
       [](v1::Scene* p) { p->mutable_boundary()->set_solid_model(v1::SolidModel(5)); }},
      {"fluid_blocks[1].shape: unknown value 4",
       [](v1::Scene* p) { p->mutable_fluid_blocks(1)->set_shape(v1::FluidShape(4)); }},
      {"periodic: at most 3 entries, got 4", [](v1::Scene* p) { p->add_periodic(false); }},
      {"fluid_blocks[2].velocity_gradient: needs 0 or 9 values, got 4",
       [](v1::Scene* p) {
         v1::FluidBlock* b = p->add_fluid_blocks();
         *b = p->fluid_blocks(0);
         b->clear_velocity_gradient();
         for (int k = 0; k < 4; ++k) b->add_velocity_gradient(0.5);
       }},
      {"fluid_blocks[0].velocity_gradient: needs 0 or 9 values, got 10",
       [](v1::Scene* p) { p->mutable_fluid_blocks(0)->add_velocity_gradient(1); }},
      {"probes[1].kind: unknown value 9",
       [](v1::Scene* p) { p->mutable_probes(1)->set_kind(v1::ProbeKind(9)); }},
  };
  for (const Case& c : cases) {
    SCOPED_TRACE(c.prefix);
    v1::Scene p = scene_to_proto(EverythingScene());
    ASSERT_TRUE(scene_from_proto(p).ok());
    c.mutate(&p);
    absl::StatusOr<Scene> s = scene_from_proto(p);
    EXPECT_TRUE(IsInvalidArgumentAt(s.status(), c.prefix));
  }
}

TEST(SceneConvertTest, ErrorsOfThisLayerThroughJson) {
  EXPECT_TRUE(
      IsInvalidArgumentAt(scene_from_json(R"({"dimension": 2, "particle_spacing": 0.05})").status(),
                          "domain: required"));
  EXPECT_TRUE(IsInvalidArgumentAt(
      scene_from_json(R"({"dimension": 3, "domain": {}, "periodic": [true, false, false, true]})")
          .status(),
      "periodic: at most 3 entries, got 4"));
  EXPECT_TRUE(
      IsInvalidArgumentAt(scene_from_json(R"({"dimension": 2, "domain": {}, "fluid_blocks": [{}, {},
                          {"velocity_gradient": [1, 2, 3, 4]}]})")
                              .status(),
                          "fluid_blocks[2].velocity_gradient: needs 0 or 9 values, got 4"));
  // An enum given as a number outside the enum (proto3 enums are open, so the parser keeps it).
  EXPECT_TRUE(IsInvalidArgumentAt(
      scene_from_json(R"({"dimension": 2, "domain": {}, "fluid": {"viscosity": 17}})").status(),
      "fluid.viscosity: unknown value 17"));
}

TEST(SceneConvertTest, WrongValuesPassThroughToTheEngine) {
  v1::Scene p = scene_to_proto(scenes::dam_break_2d());
  p.set_particle_spacing(-0.01);
  absl::StatusOr<Scene> s = scene_from_proto(p);
  ASSERT_TRUE(s.ok()) << s.status();
  EXPECT_EQ(s->particle_spacing, -0.01);
  absl::StatusOr<AnyModel> model = compile_scene(*s);
  EXPECT_TRUE(IsInvalidArgumentAt(model.status(), "particle_spacing"));

  // Through JSON, a negative block spacing and a NaN gamma are kept as they are.
  s = scene_from_json(R"({"dimension": 2, "domain": {"hi": {"x": 1, "y": 1}},
    "particle_spacing": 0.05, "fluid": {"sound_speed": 20, "gamma": "NaN"},
    "fluid_blocks": [{"box": {"hi": {"x": 0.5, "y": 0.5}}, "spacing": -0.01}]})");
  ASSERT_TRUE(s.ok()) << s.status();
  EXPECT_TRUE(std::isnan(s->fluid.gamma));
  EXPECT_EQ(s->fluid_blocks[0].spacing, -0.01);
  EXPECT_TRUE(IsInvalidArgumentAt(validate_scene(*s), "fluid.gamma"));
  s->fluid.gamma = 7;
  EXPECT_TRUE(IsInvalidArgumentAt(validate_scene(*s), "fluid_blocks[0].spacing"));

  // Out-of-range values are not replaced by defaults either.
  p = scene_to_proto(scenes::dam_break_2d());
  p.mutable_time_step()->set_cfl(-0.4);
  p.mutable_monitor()->set_max_compression(1000);
  p.set_dimension(4);
  s = scene_from_proto(p);
  ASSERT_TRUE(s.ok()) << s.status();
  EXPECT_EQ(s->time_step.cfl, -0.4);
  EXPECT_EQ(s->monitor.max_compression, 1000);
  EXPECT_EQ(s->dimension, 4);
  EXPECT_TRUE(IsInvalidArgumentAt(validate_scene(*s), "dimension"));
}

TEST(SceneConvertTest, BadJsonIsInvalidArgument) {
  const std::vector<std::string> bad = {
      R"({"dimension": 2, "domain": {}, "no_such_field": 1})",
      R"({"dimension": 2, "domain": {"lo": {"w": 1}}})",
      R"({"dimension": 2, "domain": {})",
      R"({"dimension": 2,, "domain": {}})",
      R"({"dimension": "two", "domain": {}})",
      R"({"dimension": 2, "domain": {}, "kernel": "KERNEL_GAUSSIAN"})",
      "",
  };
  for (const std::string& json : bad) {
    SCOPED_TRACE(json);
    absl::StatusOr<Scene> s = scene_from_json(json);
    EXPECT_EQ(s.status().code(), absl::StatusCode::kInvalidArgument) << s.status();
    EXPECT_FALSE(s.status().message().empty());
  }
}

}  // namespace
}  // namespace sph::service
