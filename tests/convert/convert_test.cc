// server/convert: sph.v1.Scene <-> sph::Scene by field name, and the JSON scene format. The
// engine's structs and the protos name the same fields both ways (check_schema); every example
// scene and a scene with every field away from its default survive both round trips bit for bit;
// a field the proto does not set takes sph::Scene{}'s default and a field it sets keeps its value,
// zeros included; choices and enums map by name; the errors this layer owns carry
// INVALID_ARGUMENT and the field path, while wrong values pass through to the engine.
#include "server/convert/convert.h"

#include <google/protobuf/util/json_util.h>
#include <google/protobuf/util/message_differencer.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <set>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/strings/match.h"
#include "absl/strings/str_format.h"
#include "server/convert/proto_fields.h"
#include "server/engine/compile_scene.h"
#include "server/scenes/example_scenes.h"

namespace sph {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

// An enum's value names but UNSPECIFIED, in order, read from its descriptor: the options a scene
// may write, so that these tests need no edit when a term adds a value.
std::vector<std::string> EnumOptions(const google::protobuf::EnumDescriptor* e) {
  std::vector<std::string> out;
  for (int i = 0; i < e->value_count(); ++i)
    if (e->value(i)->number() != 0) out.push_back(e->value(i)->name());
  return out;
}

// A choice message's options: the fields of its oneof `kind`, in order.
std::vector<std::string> OneofOptions(const google::protobuf::Descriptor* m) {
  std::vector<std::string> out;
  const google::protobuf::OneofDescriptor* o = m->FindOneofByName("kind");
  for (int i = 0; o != nullptr && i < o->field_count(); ++i) out.push_back(o->field(i)->name());
  return out;
}

std::string Joined(const std::vector<std::string>& v) {
  std::string s;
  for (const std::string& x : v) s += (s.empty() ? "" : ", ") + x;
  return s;
}

// Every field of a struct as "path = value" lines, doubles in hexadecimal (exact; NaN as nan):
// two structs are equal field by field, bit for bit, when their lines are.
class Flatten {
 public:
  explicit Flatten(std::vector<std::string>* out, std::string path = "")
      : out_(out), path_(std::move(path)) {}

  template <class T>
  void operator()(std::string_view name, T* x, const schema::Field& = {}) {
    const std::string p = path_.empty() ? std::string(name) : schema::cat(path_, ".", name);
    if constexpr (std::is_same_v<T, Real>) {
      out_->push_back(absl::StrFormat("%s = %a", p, *x));
    } else if constexpr (std::is_same_v<T, std::string>) {
      out_->push_back(p + " = \"" + *x + "\"");
    } else if constexpr (std::is_enum_v<T>) {
      out_->push_back(schema::cat(p, " = ", schema::name_of(*x)));
    } else if constexpr (std::is_arithmetic_v<T>) {
      out_->push_back(schema::cat(p, " = ", static_cast<int64_t>(*x)));
    } else if constexpr (schema::IsVector<T>::value) {
      out_->push_back(schema::cat(p, ".size = ", x->size()));
      for (size_t i = 0; i < x->size(); ++i) walk((*x)[i], schema::cat(p, "[", i, "]"));
    } else if constexpr (schema::IsOptional<T>::value) {
      out_->push_back(schema::cat(p, x->has_value() ? " = set" : " = not set"));
      if (x->has_value()) walk(**x, p);
    } else if constexpr (schema::IsVariant<T>::value) {
      std::visit([&](auto& a) { walk(a, schema::cat(p, ".", a.kName)); }, *x);
    } else if constexpr (schema::Visitable<T>) {
      walk(*x, p);
    } else {
      for (size_t i = 0; i < x->size(); ++i) {
        if constexpr (std::is_same_v<typename T::value_type, bool>) {
          out_->push_back(schema::cat(p, "[", i, "] = ", static_cast<int>((*x)[i])));
        } else {
          out_->push_back(absl::StrFormat("%s[%d] = %a", p, i, (*x)[i]));
        }
      }
    }
  }

 private:
  template <class T>
  void walk(T& x, const std::string& path) {
    Flatten f(out_, path);
    x.visit(f);
  }
  std::vector<std::string>* out_;
  std::string path_;
};

template <class T>
std::vector<std::string> lines(const T& t) {
  std::vector<std::string> out;
  Flatten f(&out);
  const_cast<T&>(t).visit(f);
  return out;
}

template <class T>
void ExpectFieldsEq(const T& a, const T& b) {
  const std::vector<std::string> la = lines(a), lb = lines(b);
  ASSERT_EQ(la.size(), lb.size());
  for (size_t i = 0; i < la.size(); ++i) EXPECT_EQ(la[i], lb[i]);
}

// A valid 3D scene with every field away from its default (or at a default-looking value that a
// careless conversion would replace: damping 0, a zero-spacing block), so that the round trips
// exercise every field.
Scene EverythingScene() {
  Scene s;
  s.dimension = 3;
  s.domain = {{0, 0, 0}, {1, 1, 1}};
  s.periodic = {true, false, false};
  s.particle_spacing = 0.05;
  s.support_factor = 2.5;
  s.kernel = WendlandC2Params{};
  s.gravity = {0.1, -3, 0.2};
  s.gravity_ramp_time = 0.5;
  s.fluid.rest_density = 998.2;
  s.fluid.equation_of_state = LinearEosParams{.stiffness = 400};
  s.fluid.clamp_negative_pressure = false;
  s.fluid.viscosity = LaminarViscosityParams{.kinematic_viscosity = 1e-3};
  s.fluid.density = ContinuityDensityParams{.diffusion = 0.05};
  s.fluid.shifting = ParticleShiftingParams{.coefficient = 1.5};
  s.time_step = AdaptiveTimeStep{.cfl = 0.3,
                                 .force_factor = 0.2,
                                 .viscous_factor = 0.1,
                                 .dt_max = 1e-4,
                                 .dt_min = 1e-7};
  s.walls = SolidParticleWallsParams{};
  s.boundary = {
      .model = AkinciSolids{}, .pressure = ExtrapolatedPressure{}, .layers = 2, .no_slip = true};
  s.monitor.max_compression = 0.2;
  FluidBlock box;
  box.shape = BoxShape{{0.2, 0.2, 0.2}, {0.5, 0.5, 0.5}};
  box.velocity = {1, 0, -0.5};
  box.velocity_gradient = {0, 0.1, 0, -0.1, 0, 0, 0, 0, 0.3};
  box.spacing = 0.04;
  // hydrostatic stays false: it cannot go with the gravity ramp above (the hydrostatic tank
  // example covers its round trip).
  box.taylor_green = TaylorGreenVortex{.speed = 0.5, .wavelength = 0.4};
  s.fluid_blocks.push_back(box);
  FluidBlock ball;
  ball.shape = SphereShape{{0.7, 0.7, 0.7}, 0.15};
  s.fluid_blocks.push_back(ball);
  s.obstacles.push_back({{{0.6, 0.1, 0.1}, {0.8, 0.3, 0.3}}});
  s.probes.push_back({"p.bottom-1", PressureProbe{{0.5, 0.1, 0.5}}});
  s.probes.push_back({"front_xz", FrontProbe{{1, 0, -2}}});
  s.probes.push_back({"KE", KineticEnergyProbe{}});
  s.probes.push_back({"max", MaxDensityErrorProbe{}});
  s.probes.push_back({"mean", MeanDensityErrorProbe{}});
  s.probe_every_steps = 7;
  return s;
}

// The 2D dam break with reflecting walls of damping 0, a fixed step, artificial viscosity with
// both coefficients and a probe of every kind (water height needs an "up" off periodic axes).
Scene ReflectingDamBreak() {
  Scene s = scenes::dam_break_2d();
  s.walls = ReflectWallsParams{.damping = 0};
  s.time_step = FixedTimeStep{.dt = 1e-4};
  s.fluid.viscosity = ArtificialViscosityParams{.alpha = 0.1, .beta = 0.2};
  s.fluid.equation_of_state = TaitParams{.gamma = 1, .stiffness = 1e5};
  s.probes.push_back({"front", FrontProbe{}});
  s.probes.push_back({"height", WaterHeightProbe{{0.1, 1, 0}}});
  s.probes.push_back({"p_wall", PressureProbe{{0.02, 0.1, 0}}});
  s.probes.push_back({"ke", KineticEnergyProbe{}});
  return s;
}

std::vector<std::pair<std::string, Scene>> AllScenes() {
  std::vector<std::pair<std::string, Scene>> all;
  for (const std::string& name : scenes::names()) all.emplace_back(name, scenes::example(name));
  all.emplace_back("everything", EverythingScene());
  all.emplace_back("reflecting_dam_break", ReflectingDamBreak());
  return all;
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

absl::StatusOr<Scene> from_json(const std::string& json) { return convert::scene_from_json(json); }

TEST(Schema, EngineStructsAndProtosNameTheSameFields) {
  EXPECT_TRUE(convert::check_schema<Scene>(v1::Scene::descriptor()).ok())
      << convert::check_schema<Scene>(v1::Scene::descriptor());
  EXPECT_TRUE(convert::check_schema<Diagnostics>(v1::Diagnostics::descriptor()).ok())
      << convert::check_schema<Diagnostics>(v1::Diagnostics::descriptor());
  EXPECT_TRUE(convert::check_schema<Diagnosis>(v1::Diagnosis::descriptor()).ok())
      << convert::check_schema<Diagnosis>(v1::Diagnosis::descriptor());
}

// check_schema() is the guard of the whole mechanism: it must see a struct the proto does not
// match.
TEST(Schema, MismatchesAreFound) {
  // Box against Vec3: the engine's lo/hi are no fields of Vec3.
  const absl::Status st = convert::check_schema<Box>(v1::Vec3::descriptor());
  EXPECT_EQ(st.code(), absl::StatusCode::kInternal);
  EXPECT_TRUE(absl::StrContains(st.message(), "lo")) << st;
  // Vec3 against Box: the proto's lo, hi have no engine field.
  EXPECT_FALSE(convert::check_schema<Vec3>(v1::Box::descriptor()).ok());
  // A choice against a message of another choice's alternatives.
  EXPECT_FALSE(convert::check_schema<FluidParams>(v1::TimeStep::descriptor()).ok());
}

TEST(SceneConvert, TestScenesAreValid) {
  for (const auto& [name, scene] : AllScenes()) {
    EXPECT_TRUE(validate_scene(scene).ok()) << name << ": " << validate_scene(scene);
  }
}

TEST(SceneConvert, ProtoRoundTripKeepsEveryField) {
  for (const auto& [name, scene] : AllScenes()) {
    SCOPED_TRACE(name);
    absl::StatusOr<Scene> back = convert::scene_from_proto(convert::scene_to_proto(scene));
    ASSERT_TRUE(back.ok()) << back.status();
    ExpectFieldsEq(*back, scene);
  }
}

TEST(SceneConvert, JsonRoundTripKeepsEveryField) {
  for (const auto& [name, scene] : AllScenes()) {
    SCOPED_TRACE(name);
    const std::string json = convert::scene_to_json(scene);
    absl::StatusOr<Scene> back = from_json(json);
    ASSERT_TRUE(back.ok()) << back.status() << "\n" << json;
    ExpectFieldsEq(*back, scene);
    EXPECT_EQ(convert::scene_to_json(*back), json);
  }
}

// Found by scene_proto_fuzzer: protobuf's JSON parser reads "-0" as 0, so a file written with a
// negative zero read back as another scene, and a second write differed from the first.
TEST(SceneConvert, NegativeZerosAreWrittenAsZero) {
  Scene scene = EverythingScene();
  scene.gravity.x = -0.0;
  std::get<BoxShape>(scene.fluid_blocks[0].shape).lo.x = -0.0;
  scene.fluid_blocks[0].velocity_gradient[0] = -0.0;
  const std::string json = convert::scene_to_json(scene);
  EXPECT_FALSE(absl::StrContains(json, "-0,")) << json;
  absl::StatusOr<Scene> back = from_json(json);
  ASSERT_TRUE(back.ok()) << back.status();
  EXPECT_EQ(convert::scene_to_json(*back), json);
}

TEST(SceneConvert, ToProtoSetsEveryFieldAndNamesEveryChoice) {
  const v1::Scene p = convert::scene_to_proto(scenes::dam_break_2d());
  EXPECT_TRUE(p.has_support_factor());
  EXPECT_TRUE(p.has_probe_every_steps());
  EXPECT_TRUE(p.fluid().has_clamp_negative_pressure());
  EXPECT_EQ(p.kernel(), v1::KERNEL_CUBIC_SPLINE);
  EXPECT_EQ(p.fluid().equation_of_state().kind_case(), v1::EquationOfState::kTait);
  EXPECT_TRUE(p.fluid().equation_of_state().tait().has_gamma());
  EXPECT_EQ(p.fluid().viscosity().kind_case(), v1::Viscosity::kArtificial);
  EXPECT_EQ(p.fluid().density().kind_case(), v1::DensityMethod::kSummation);
  EXPECT_FALSE(p.fluid().has_shifting());
  EXPECT_EQ(p.time_step().kind_case(), v1::TimeStep::kAdaptive);
  EXPECT_EQ(p.walls().kind_case(), v1::Walls::kSolidParticles);
  EXPECT_EQ(p.boundary().model(), v1::SOLID_MODEL_REST_DENSITY);
  EXPECT_EQ(p.periodic_size(), 3);
  ASSERT_EQ(p.fluid_blocks_size(), 1);
  EXPECT_EQ(p.fluid_blocks(0).shape().kind_case(), v1::Shape::kBox);
  EXPECT_EQ(p.fluid_blocks(0).velocity_gradient_size(), 0) << "all zero is written empty";
  EXPECT_FALSE(p.fluid_blocks(0).has_taylor_green());
  // A set gradient is written whole.
  const v1::Scene e = convert::scene_to_proto(EverythingScene());
  EXPECT_EQ(e.fluid_blocks(0).velocity_gradient_size(), 9);
  EXPECT_EQ(e.probes(1).kind().kind_case(), v1::ProbeKind::kFront);
}

TEST(SceneConvert, JsonUsesProtoFieldNamesAndTwoSpaceIndent) {
  const std::string json = convert::scene_to_json(scenes::lecture_demo());
  EXPECT_TRUE(absl::StartsWith(json, "{\n  \"")) << json;
  EXPECT_TRUE(absl::StrContains(json, "\n  \"dimension\": 2,\n")) << json;
  EXPECT_TRUE(absl::StrContains(json, "\"particle_spacing\": 0.1")) << json;
  EXPECT_TRUE(absl::StrContains(json, "\"kernel\": \"KERNEL_CUBIC_SPLINE\"")) << json;
  EXPECT_TRUE(absl::StrContains(json, "\"reflect\": {\n")) << json;
  EXPECT_TRUE(absl::StrContains(json, "\"damping\": 0.3")) << json;
  EXPECT_FALSE(absl::StrContains(json, "particleSpacing")) << json;
}

// Only the required fields, the sound speed and one block; camelCase and snake_case names
// mixed, as the JSON mapping allows.
constexpr char kMinimalJson[] = R"({
  "dimension": 2,
  "domain": {"lo": {"x": 0, "y": 0}, "hi": {"x": 1, "y": 1}},
  "particleSpacing": 0.02,
  "fluid": {"equationOfState": {"tait": {"sound_speed": 20}}},
  "fluid_blocks": [{"shape": {"box": {"lo": {}, "hi": {"x": 0.5, "y": 0.5}}}}]
})";

TEST(SceneConvert, FieldsNotSetTakeTheEngineDefaults) {
  absl::StatusOr<Scene> s = from_json(kMinimalJson);
  ASSERT_TRUE(s.ok()) << s.status();
  // The defaults, spelled out (the engine's initialisers, which docs/scene_reference.md lists).
  EXPECT_EQ(s->support_factor, 2.0);
  EXPECT_TRUE(std::holds_alternative<CubicSplineParams>(s->kernel));
  EXPECT_EQ(s->gravity, (Vec3{0, -9.81, 0}));
  EXPECT_EQ(s->fluid.rest_density, 1000);
  EXPECT_EQ(std::get<TaitParams>(s->fluid.equation_of_state).gamma, 7);
  EXPECT_EQ(std::get<TaitParams>(s->fluid.equation_of_state).sound_speed, 20);
  EXPECT_TRUE(s->fluid.clamp_negative_pressure);
  EXPECT_TRUE(std::holds_alternative<NoViscosityParams>(s->fluid.viscosity));
  EXPECT_TRUE(std::holds_alternative<SummationDensityParams>(s->fluid.density));
  EXPECT_FALSE(s->fluid.shifting.has_value());
  EXPECT_EQ(std::get<AdaptiveTimeStep>(s->time_step).cfl, 0.4);
  EXPECT_TRUE(std::holds_alternative<SolidParticleWallsParams>(s->walls));
  EXPECT_TRUE(std::holds_alternative<RestDensitySolids>(s->boundary.model));
  EXPECT_EQ(s->monitor.max_compression, 0.5);
  EXPECT_EQ(s->probe_every_steps, 1);
  // And field by field, they are sph::Scene{}'s.
  Scene expected;
  expected.dimension = 2;
  expected.domain = {{0, 0, 0}, {1, 1, 0}};
  expected.particle_spacing = 0.02;
  expected.fluid.equation_of_state = TaitParams{.sound_speed = 20};
  FluidBlock block;
  block.shape = BoxShape{{0, 0, 0}, {0.5, 0.5, 0}};
  expected.fluid_blocks.push_back(block);
  ExpectFieldsEq(*s, expected);
  EXPECT_TRUE(compile_scene(*s).ok());
}

// A value that is set is the scene's, also where it equals 0 or the proto's default.
TEST(SceneConvert, SetZerosAreKept) {
  for (const char* gravity : {R"("gravity": {})", R"("gravity": {"x": 0, "y": 0, "z": 0})"}) {
    SCOPED_TRACE(gravity);
    std::string json = kMinimalJson;
    json.insert(1, std::string(gravity) + ",");
    absl::StatusOr<Scene> s = from_json(json);
    ASSERT_TRUE(s.ok()) << s.status();
    EXPECT_EQ(s->gravity, (Vec3{0, 0, 0}));
  }
  std::string json = kMinimalJson;
  json.insert(1, R"("walls": {"reflect": {"damping": 0}}, "support_factor": 0,)");
  absl::StatusOr<Scene> s = from_json(json);
  ASSERT_TRUE(s.ok()) << s.status();
  EXPECT_EQ(std::get<ReflectWallsParams>(s->walls).damping, 0);
  EXPECT_EQ(s->support_factor, 0) << "a set 0 is not the default";
  EXPECT_TRUE(IsInvalidArgumentAt(validate_scene(*s), "support_factor: must be in [1.2, 4]"));
  // A method named without parameters takes its own defaults.
  json = kMinimalJson;
  json.insert(1, R"("walls": {"reflect": {}}, "time_step": {"adaptive": {}},)");
  s = from_json(json);
  ASSERT_TRUE(s.ok()) << s.status();
  EXPECT_EQ(std::get<ReflectWallsParams>(s->walls).damping, 0.3);
}

TEST(SceneConvert, ChoicesAndEnumsMapByName) {
  const std::string json = R"({
    "dimension": 3, "domain": {"lo": {}, "hi": {"x": 1, "y": 1, "z": 1}},
    "particle_spacing": 0.1, "kernel": "KERNEL_WENDLAND_C2",
    "fluid": {"equation_of_state": {"linear": {"stiffness": 400}},
              "viscosity": {"artificial": {"alpha": 0.1}},
              "density": {"continuity": {"diffusion": 0.1}}, "shifting": {}},
    "time_step": {"fixed": {"dt": 1e-4}},
    "walls": {"reflect": {"damping": 0.5}},
    "boundary": {"model": "SOLID_MODEL_AKINCI", "layers": 3, "no_slip": true},
    "fluid_blocks": [{"shape": {"sphere": {"center": {"x": 0.5, "y": 0.5, "z": 0.5},
                                           "radius": 0.2}}}],
    "probes": [{"name": "wh", "kind": {"water_height": {"point": {"x": 0.5}}}},
               {"name": "f", "kind": {"front": {}}}]
  })";
  absl::StatusOr<Scene> s = from_json(json);
  ASSERT_TRUE(s.ok()) << s.status();
  EXPECT_TRUE(std::holds_alternative<WendlandC2Params>(s->kernel));
  EXPECT_EQ(std::get<LinearEosParams>(s->fluid.equation_of_state).stiffness, 400);
  EXPECT_EQ(std::get<ArtificialViscosityParams>(s->fluid.viscosity).alpha, 0.1);
  EXPECT_EQ(std::get<ArtificialViscosityParams>(s->fluid.viscosity).beta, 0);
  EXPECT_EQ(std::get<ContinuityDensityParams>(s->fluid.density).diffusion, 0.1);
  ASSERT_TRUE(s->fluid.shifting.has_value());
  EXPECT_EQ(s->fluid.shifting->coefficient, ParticleShiftingParams{}.coefficient);
  EXPECT_EQ(std::get<FixedTimeStep>(s->time_step).dt, 1e-4);
  EXPECT_EQ(std::get<ReflectWallsParams>(s->walls).damping, 0.5);
  EXPECT_TRUE(std::holds_alternative<AkinciSolids>(s->boundary.model));
  EXPECT_EQ(s->boundary.layers, 3);
  EXPECT_TRUE(s->boundary.no_slip);
  EXPECT_EQ(std::get<SphereShape>(s->fluid_blocks[0].shape).radius, 0.2);
  ASSERT_EQ(s->probes.size(), 2u);
  EXPECT_EQ(probe_kind(s->probes[0]), ProbeKind::kWaterHeight);
  EXPECT_EQ(std::get<WaterHeightProbe>(s->probes[0].kind).point.x, 0.5);
  EXPECT_EQ(std::get<FrontProbe>(s->probes[1].kind).direction, (Vec3{1, 0, 0}))
      << "the engine's default direction";
}

TEST(SceneConvert, ErrorsOfThisLayerNameTheProtoField) {
  struct Case {
    std::string want;
    std::function<void(v1::Scene*)> mutate;
  };
  const std::vector<Case> cases = {
      {"dimension: required", [](v1::Scene* p) { p->clear_dimension(); }},
      {"domain: required", [](v1::Scene* p) { p->clear_domain(); }},
      {"particle_spacing: required", [](v1::Scene* p) { p->clear_particle_spacing(); }},
      {"kernel: unknown value 17; one of " + Joined(EnumOptions(v1::Kernel_descriptor())),
       [](v1::Scene* p) { p->set_kernel(static_cast<v1::Kernel>(17)); }},
      {"boundary.model: unknown value 9; one of " +
           Joined(EnumOptions(v1::SolidModel_descriptor())),
       [](v1::Scene* p) { p->mutable_boundary()->set_model(static_cast<v1::SolidModel>(9)); }},
      {"fluid.viscosity: name one of " + Joined(OneofOptions(v1::Viscosity::descriptor())),
       [](v1::Scene* p) { p->mutable_fluid()->mutable_viscosity()->Clear(); }},
      {"time_step: name one of adaptive, fixed",
       [](v1::Scene* p) { p->mutable_time_step()->Clear(); }},
      {"fluid.equation_of_state.linear.stiffness: required",
       [](v1::Scene* p) { p->mutable_fluid()->mutable_equation_of_state()->mutable_linear(); }},
      {"periodic: at most 3 entries, got 4",
       [](v1::Scene* p) {
         p->clear_periodic();
         for (int i = 0; i < 4; ++i) p->add_periodic(false);
       }},
      {"fluid_blocks[0].velocity_gradient: needs 0 or 9 values, got 2",
       [](v1::Scene* p) {
         p->mutable_fluid_blocks(0)->add_velocity_gradient(1);
         p->mutable_fluid_blocks(0)->add_velocity_gradient(2);
       }},
      {"fluid_blocks[0].shape: name one of box, sphere",
       [](v1::Scene* p) { p->mutable_fluid_blocks(0)->mutable_shape()->Clear(); }},
      {"probes[0].kind: required: one of pressure, water_height, front, kinetic_energy, "
       "max_density_error, mean_density_error, wall_pressure",
       [](v1::Scene* p) { p->add_probes()->set_name("x"); }},
      {"probes[0].name: required",
       [](v1::Scene* p) { p->add_probes()->mutable_kind()->mutable_kinetic_energy(); }},
  };
  for (const Case& c : cases) {
    SCOPED_TRACE(c.want);
    v1::Scene p = convert::scene_to_proto(scenes::dam_break_2d());
    c.mutate(&p);
    absl::StatusOr<Scene> s = convert::scene_from_proto(p);
    ASSERT_FALSE(s.ok());
    EXPECT_EQ(s.status().code(), absl::StatusCode::kInvalidArgument);
    EXPECT_EQ(s.status().message(), c.want);
  }
}

TEST(SceneConvert, BadJsonIsInvalidArgumentWithTheParsersMessage) {
  for (const char* json : {"{", "[]", R"({"dimension": "two"})", R"({"no_such_field": 1})",
                           R"({"fluid": {"viscosity": "VISCOSITY_LAMINAR"}})"}) {
    SCOPED_TRACE(json);
    absl::StatusOr<Scene> s = from_json(json);
    ASSERT_FALSE(s.ok());
    EXPECT_EQ(s.status().code(), absl::StatusCode::kInvalidArgument);
    EXPECT_FALSE(s.status().message().empty());
  }
}

// Values the engine judges pass through unchanged, NaN and negatives included.
TEST(SceneConvert, WrongValuesPassThroughToTheEngine) {
  v1::Scene p = convert::scene_to_proto(scenes::dam_break_2d());
  p.mutable_fluid()->mutable_equation_of_state()->mutable_tait()->set_gamma(kNaN);
  p.mutable_fluid_blocks(0)->set_spacing(-1);
  p.mutable_time_step()->mutable_adaptive()->set_cfl(-0.4);
  absl::StatusOr<Scene> s = convert::scene_from_proto(p);
  ASSERT_TRUE(s.ok()) << s.status();
  EXPECT_TRUE(std::isnan(std::get<TaitParams>(s->fluid.equation_of_state).gamma));
  EXPECT_EQ(s->fluid_blocks[0].spacing, -1);
  EXPECT_EQ(std::get<AdaptiveTimeStep>(s->time_step).cfl, -0.4);
  EXPECT_TRUE(IsInvalidArgumentAt(validate_scene(*s), "fluid.equation_of_state.tait.gamma"));
}

TEST(ReportConvert, DiagnosticsAndDiagnosisRoundTrip) {
  Diagnostics d;
  d.step = 12;
  d.time = 0.25;
  d.dt = 1e-4;
  d.dt_reason = DtReason::kViscous;
  d.max_speed = 3;
  d.max_density_error = 0.01;
  d.mean_density_error = 0.002;
  d.kinetic_energy = 7;
  d.num_fluid = 100;
  d.num_solid = 50;
  d.wall_seconds = 0.5;
  const v1::Diagnostics p = convert::to_proto(d);
  EXPECT_EQ(p.dt_reason(), v1::DT_REASON_VISCOUS);
  EXPECT_EQ(p.step_wall_seconds(), 0.5);
  Diagnostics back;
  ASSERT_TRUE(convert::from_proto(p, &back).ok());
  ExpectFieldsEq(back, d);

  Diagnosis g;
  g.check = DivergenceCheck::kLeftDomain;
  g.step = 3;
  g.time = 1;
  g.particle = 9;
  g.message = "LEFT_DOMAIN: ...";
  Diagnosis gb;
  ASSERT_TRUE(convert::from_proto(convert::to_proto(g), &gb).ok());
  ExpectFieldsEq(gb, g);
  // The engine's kNone has no proto value of its own: UNSPECIFIED, and back.
  EXPECT_EQ(convert::to_proto(DivergenceCheck::kNone), v1::DIVERGENCE_CHECK_UNSPECIFIED);
  EXPECT_EQ(convert::to_proto(DivergenceCheck::kTimeStepFloor),
            v1::DIVERGENCE_CHECK_TIME_STEP_FLOOR);
  // An unknown value is an error naming the field and the values.
  v1::Diagnostics bad = p;
  bad.set_dt_reason(static_cast<v1::DtReason>(77));
  const absl::Status st = convert::from_proto(bad, &back);
  EXPECT_TRUE(absl::StartsWith(st.message(), "diagnostics.dt_reason: unknown value 77; one of "))
      << st;
}

TEST(SceneChoices, EveryChoiceOfTheSceneWithItsOptions) {
  std::set<std::string> fields;
  for (const v1::SceneChoice& c : convert::scene_choices()) {
    fields.insert(c.field());
    const std::vector<std::string> options(c.options().begin(), c.options().end());
    // The options are the descriptor's, in its order (so a new term needs no edit here), and
    // hold the methods the lecture names.
    if (c.field() == "fluid.viscosity") {
      EXPECT_EQ(options, OneofOptions(v1::Viscosity::descriptor()));
      EXPECT_EQ(options.front(), "none");
      EXPECT_TRUE(std::count(options.begin(), options.end(), "laminar"));
    }
    if (c.field() == "kernel") {
      EXPECT_EQ(options, EnumOptions(v1::Kernel_descriptor()));
      EXPECT_EQ(options.front(), "KERNEL_CUBIC_SPLINE");
    }
  }
  EXPECT_EQ(fields, (std::set<std::string>{"kernel", "fluid.equation_of_state", "fluid.viscosity",
                                           "fluid.density", "time_step", "walls", "boundary.model",
                                           "boundary.pressure", "fluid_blocks[].shape",
                                           "probes[].kind", "bodies[].shape", "bodies[].motion"}));
}

// The compiled facts name the chosen terms as the scene names them.
TEST(CompiledFacts, NameTheChosenTerms) {
  absl::StatusOr<AnyModel> m = compile_scene(ReflectingDamBreak());
  ASSERT_TRUE(m.ok()) << m.status();
  const v1::CompiledFacts f = convert::compiled_facts(*std::get<ModelPtr<2>>(*m), 1234);
  const std::vector<std::string> terms(f.active_terms().begin(), f.active_terms().end());
  for (const char* t : {"kernel:cubic_spline", "eos:tait", "viscosity:artificial",
                        "walls:reflect", "gravity"}) {
    EXPECT_NE(std::find(terms.begin(), terms.end(), t), terms.end()) << t;
  }
  EXPECT_EQ(f.estimated_bytes(), 1234);
  EXPECT_EQ(f.initial_dt_reason(), v1::DT_REASON_FIXED);
  // c0 = sqrt(B / rho0) = 10 m/s for water falling 2 m: the facts carry the model's warning.
  ASSERT_EQ(f.warnings_size(), 1);
  EXPECT_EQ(f.warnings(0).substr(0, 40), "fluid.equation_of_state: the sound speed");
  Scene s = ReflectingDamBreak();
  s.fluid.viscosity = ArtificialViscosityParams{.alpha = 0.5};
  absl::StatusOr<AnyModel> w = compile_scene(s);
  ASSERT_TRUE(w.ok()) << w.status();
  const v1::CompiledFacts fw = convert::compiled_facts(*std::get<ModelPtr<2>>(*w), 0);
  ASSERT_EQ(fw.warnings_size(), 2);
  EXPECT_EQ(fw.warnings(1).substr(0, 44), "fluid.viscosity.artificial.alpha: 0.5 is out");
}

}  // namespace
}  // namespace sph
