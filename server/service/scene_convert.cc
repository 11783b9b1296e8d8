#include "server/service/scene_convert.h"

#include <google/protobuf/util/json_util.h>

#include <cstddef>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/strings/str_cat.h"

namespace sph::service {
namespace {

// Engine defaults for fields whose proto default (0) stands for "use the default".
constexpr Real kDefaultRestDensity = 1000;
constexpr Real kDefaultGamma = 7;
constexpr Real kDefaultSupportFactor = 2;
constexpr Real kDefaultCfl = 0.4;
constexpr Real kDefaultForceFactor = 0.25;
constexpr Real kDefaultViscousFactor = 0.125;
constexpr Real kDefaultMaxCompression = 0.5;
constexpr Real kDefaultReflectDamping = 0.3;
constexpr Vec3 kDefaultGravity{0, -9.81, 0};

Real or_default(double value, Real def) { return value == 0 ? def : value; }

absl::Status unknown_enum(const std::string& path, int value) {
  return absl::InvalidArgumentError(absl::StrCat(path, ": unknown value ", value));
}

Vec3 from_proto(const v1::Vec3& v) { return {v.x(), v.y(), v.z()}; }
Box from_proto(const v1::Box& b) { return {from_proto(b.lo()), from_proto(b.hi())}; }

void to_proto(const Vec3& v, v1::Vec3* out) {
  out->set_x(v.x);
  out->set_y(v.y);
  out->set_z(v.z);
}
void to_proto(const Box& b, v1::Box* out) {
  to_proto(b.lo, out->mutable_lo());
  to_proto(b.hi, out->mutable_hi());
}

// Proto enum -> engine enum. Each returns false for a value outside the proto enum.
bool convert(v1::Kernel k, KernelKind* out) {
  switch (k) {
    case v1::KERNEL_UNSPECIFIED:
    case v1::KERNEL_CUBIC_SPLINE:
      *out = KernelKind::kCubicSpline;
      return true;
    case v1::KERNEL_WENDLAND_C2:
      *out = KernelKind::kWendlandC2;
      return true;
    default:
      return false;
  }
}
bool convert(v1::EquationOfState k, EosKind* out) {
  switch (k) {
    case v1::EQUATION_OF_STATE_UNSPECIFIED:
    case v1::EQUATION_OF_STATE_TAIT:
      *out = EosKind::kTait;
      return true;
    case v1::EQUATION_OF_STATE_LINEAR:
      *out = EosKind::kLinear;
      return true;
    default:
      return false;
  }
}
bool convert(v1::Viscosity k, ViscosityKind* out) {
  switch (k) {
    case v1::VISCOSITY_UNSPECIFIED:
    case v1::VISCOSITY_NONE:
      *out = ViscosityKind::kNone;
      return true;
    case v1::VISCOSITY_LAMINAR:
      *out = ViscosityKind::kLaminar;
      return true;
    case v1::VISCOSITY_ARTIFICIAL:
      *out = ViscosityKind::kArtificial;
      return true;
    default:
      return false;
  }
}
bool convert(v1::DensityMethod k, DensityMethod* out) {
  switch (k) {
    case v1::DENSITY_METHOD_UNSPECIFIED:
    case v1::DENSITY_METHOD_SUMMATION:
      *out = DensityMethod::kSummation;
      return true;
    case v1::DENSITY_METHOD_CONTINUITY:
      *out = DensityMethod::kContinuity;
      return true;
    default:
      return false;
  }
}
bool convert(v1::WallKind k, WallKind* out) {
  switch (k) {
    case v1::WALL_KIND_UNSPECIFIED:
    case v1::WALL_KIND_SOLID_PARTICLES:
      *out = WallKind::kSolidParticles;
      return true;
    case v1::WALL_KIND_REFLECT:
      *out = WallKind::kReflect;
      return true;
    default:
      return false;
  }
}
bool convert(v1::SolidModel k, SolidModel* out) {
  switch (k) {
    case v1::SOLID_MODEL_UNSPECIFIED:
    case v1::SOLID_MODEL_REST_DENSITY:
      *out = SolidModel::kRestDensity;
      return true;
    case v1::SOLID_MODEL_AKINCI:
      *out = SolidModel::kAkinci;
      return true;
    default:
      return false;
  }
}
bool convert(v1::TimeStepMode k, TimeStepMode* out) {
  switch (k) {
    case v1::TIME_STEP_MODE_UNSPECIFIED:
    case v1::TIME_STEP_MODE_ADAPTIVE:
      *out = TimeStepMode::kAdaptive;
      return true;
    case v1::TIME_STEP_MODE_FIXED:
      *out = TimeStepMode::kFixed;
      return true;
    default:
      return false;
  }
}
bool convert(v1::FluidShape k, FluidShape* out) {
  switch (k) {
    case v1::FLUID_SHAPE_UNSPECIFIED:
    case v1::FLUID_SHAPE_BOX:
      *out = FluidShape::kBox;
      return true;
    case v1::FLUID_SHAPE_SPHERE:
      *out = FluidShape::kSphere;
      return true;
    default:
      return false;
  }
}

bool convert(v1::ProbeKind k, ProbeKind* out) {
  switch (k) {
    case v1::PROBE_KIND_UNSPECIFIED:
      *out = ProbeKind::kUnspecified;  // the engine reports it as unset
      return true;
    case v1::PROBE_KIND_PRESSURE:
      *out = ProbeKind::kPressure;
      return true;
    case v1::PROBE_KIND_WATER_HEIGHT:
      *out = ProbeKind::kWaterHeight;
      return true;
    case v1::PROBE_KIND_FRONT:
      *out = ProbeKind::kFront;
      return true;
    case v1::PROBE_KIND_KINETIC_ENERGY:
      *out = ProbeKind::kKineticEnergy;
      return true;
    case v1::PROBE_KIND_MAX_DENSITY_ERROR:
      *out = ProbeKind::kMaxDensityError;
      return true;
    case v1::PROBE_KIND_MEAN_DENSITY_ERROR:
      *out = ProbeKind::kMeanDensityError;
      return true;
    default:
      return false;
  }
}

// Engine enum -> proto enum. An engine value outside its enum (not a valid scene) becomes
// UNSPECIFIED.
v1::Kernel to_proto(KernelKind k) {
  switch (k) {
    case KernelKind::kCubicSpline:
      return v1::KERNEL_CUBIC_SPLINE;
    case KernelKind::kWendlandC2:
      return v1::KERNEL_WENDLAND_C2;
  }
  return v1::KERNEL_UNSPECIFIED;
}
v1::EquationOfState to_proto(EosKind k) {
  switch (k) {
    case EosKind::kTait:
      return v1::EQUATION_OF_STATE_TAIT;
    case EosKind::kLinear:
      return v1::EQUATION_OF_STATE_LINEAR;
  }
  return v1::EQUATION_OF_STATE_UNSPECIFIED;
}
v1::Viscosity to_proto(ViscosityKind k) {
  switch (k) {
    case ViscosityKind::kNone:
      return v1::VISCOSITY_NONE;
    case ViscosityKind::kLaminar:
      return v1::VISCOSITY_LAMINAR;
    case ViscosityKind::kArtificial:
      return v1::VISCOSITY_ARTIFICIAL;
  }
  return v1::VISCOSITY_UNSPECIFIED;
}
v1::DensityMethod to_proto(DensityMethod k) {
  switch (k) {
    case DensityMethod::kSummation:
      return v1::DENSITY_METHOD_SUMMATION;
    case DensityMethod::kContinuity:
      return v1::DENSITY_METHOD_CONTINUITY;
  }
  return v1::DENSITY_METHOD_UNSPECIFIED;
}
v1::WallKind to_proto(WallKind k) {
  switch (k) {
    case WallKind::kReflect:
      return v1::WALL_KIND_REFLECT;
    case WallKind::kSolidParticles:
      return v1::WALL_KIND_SOLID_PARTICLES;
  }
  return v1::WALL_KIND_UNSPECIFIED;
}
v1::SolidModel to_proto(SolidModel k) {
  switch (k) {
    case SolidModel::kRestDensity:
      return v1::SOLID_MODEL_REST_DENSITY;
    case SolidModel::kAkinci:
      return v1::SOLID_MODEL_AKINCI;
  }
  return v1::SOLID_MODEL_UNSPECIFIED;
}
v1::TimeStepMode to_proto(TimeStepMode k) {
  switch (k) {
    case TimeStepMode::kFixed:
      return v1::TIME_STEP_MODE_FIXED;
    case TimeStepMode::kAdaptive:
      return v1::TIME_STEP_MODE_ADAPTIVE;
  }
  return v1::TIME_STEP_MODE_UNSPECIFIED;
}
v1::FluidShape to_proto(FluidShape k) {
  switch (k) {
    case FluidShape::kBox:
      return v1::FLUID_SHAPE_BOX;
    case FluidShape::kSphere:
      return v1::FLUID_SHAPE_SPHERE;
  }
  return v1::FLUID_SHAPE_UNSPECIFIED;
}

v1::ProbeKind to_proto(ProbeKind k) {
  switch (k) {
    case ProbeKind::kUnspecified:
      return v1::PROBE_KIND_UNSPECIFIED;
    case ProbeKind::kPressure:
      return v1::PROBE_KIND_PRESSURE;
    case ProbeKind::kWaterHeight:
      return v1::PROBE_KIND_WATER_HEIGHT;
    case ProbeKind::kFront:
      return v1::PROBE_KIND_FRONT;
    case ProbeKind::kKineticEnergy:
      return v1::PROBE_KIND_KINETIC_ENERGY;
    case ProbeKind::kMaxDensityError:
      return v1::PROBE_KIND_MAX_DENSITY_ERROR;
    case ProbeKind::kMeanDensityError:
      return v1::PROBE_KIND_MEAN_DENSITY_ERROR;
  }
  return v1::PROBE_KIND_UNSPECIFIED;
}

absl::Status fluid_from_proto(const v1::FluidParams& p, FluidParams* f) {
  f->rest_density = or_default(p.rest_density(), kDefaultRestDensity);
  if (!convert(p.eos(), &f->eos)) return unknown_enum("fluid.eos", p.eos());
  f->gamma = or_default(p.gamma(), kDefaultGamma);
  f->tait_stiffness = p.tait_stiffness();
  f->sound_speed = p.sound_speed();
  f->linear_stiffness = p.linear_stiffness();
  f->clamp_negative_pressure = !p.allow_negative_pressure();
  if (!convert(p.viscosity(), &f->viscosity)) {
    return unknown_enum("fluid.viscosity", p.viscosity());
  }
  f->kinematic_viscosity = p.kinematic_viscosity();
  f->alpha = p.alpha();
  f->beta = p.beta();
  if (!convert(p.density(), &f->density)) return unknown_enum("fluid.density", p.density());
  f->density_diffusion = p.density_diffusion();
  f->particle_shifting = p.particle_shifting();
  return absl::OkStatus();
}

absl::Status time_step_from_proto(const v1::TimeStepParams& p, TimeStepParams* t) {
  if (!convert(p.mode(), &t->mode)) return unknown_enum("time_step.mode", p.mode());
  t->dt = p.dt();
  t->cfl = or_default(p.cfl(), kDefaultCfl);
  t->force_factor = or_default(p.force_factor(), kDefaultForceFactor);
  t->viscous_factor = or_default(p.viscous_factor(), kDefaultViscousFactor);
  t->dt_min = p.dt_min();
  return absl::OkStatus();
}

absl::Status boundary_from_proto(const v1::BoundaryParams& p, BoundaryParams* b) {
  if (!convert(p.walls(), &b->walls)) return unknown_enum("boundary.walls", p.walls());
  if (!convert(p.solid_model(), &b->solid_model)) {
    return unknown_enum("boundary.solid_model", p.solid_model());
  }
  b->layers = p.layers();
  b->reflect_damping = p.has_reflect_damping() ? p.reflect_damping() : kDefaultReflectDamping;
  b->no_slip = p.no_slip();
  return absl::OkStatus();
}

absl::Status block_from_proto(const v1::FluidBlock& p, const std::string& path, FluidBlock* b) {
  if (!convert(p.shape(), &b->shape)) return unknown_enum(path + ".shape", p.shape());
  b->box = from_proto(p.box());
  b->center = from_proto(p.center());
  b->radius = p.radius();
  b->velocity = from_proto(p.velocity());
  const int n = p.velocity_gradient_size();
  if (n != 0 && n != 9) {
    return absl::InvalidArgumentError(
        absl::StrCat(path, ".velocity_gradient: needs 0 or 9 values, got ", n));
  }
  b->velocity_gradient = {};
  for (int k = 0; k < n; ++k) b->velocity_gradient[k] = p.velocity_gradient(k);
  b->spacing = p.spacing();
  b->hydrostatic = p.hydrostatic();
  b->taylor_green_speed = p.taylor_green_speed();
  b->taylor_green_wavelength = p.taylor_green_wavelength();
  return absl::OkStatus();
}

absl::Status probe_from_proto(const v1::Probe& p, const std::string& path, ProbeSpec* out) {
  out->name = p.name();
  if (!convert(p.kind(), &out->kind)) return unknown_enum(path + ".kind", p.kind());
  out->point = from_proto(p.point());
  // An unset direction is +x; a set one (even all zero) is the user's, for the engine to judge.
  out->direction = p.has_direction() ? from_proto(p.direction()) : Vec3{1, 0, 0};
  return absl::OkStatus();
}

// Re-indents compact JSON (as MessageToJsonString prints it without whitespace) with two
// spaces per level and "key": value. Protobuf's own add_whitespace indents by one space.
std::string indent_json(const std::string& compact) {
  std::string out;
  out.reserve(compact.size() * 2);
  int depth = 0;
  bool in_string = false, escaped = false;
  auto newline = [&] {
    out += '\n';
    out.append(2 * depth, ' ');
  };
  for (size_t i = 0; i < compact.size(); ++i) {
    const char c = compact[i];
    if (in_string) {
      out += c;
      if (escaped) {
        escaped = false;
      } else if (c == '\\') {
        escaped = true;
      } else if (c == '"') {
        in_string = false;
      }
      continue;
    }
    switch (c) {
      case '"':
        in_string = true;
        out += c;
        break;
      case '{':
      case '[':
        out += c;
        if (i + 1 < compact.size() && (compact[i + 1] == '}' || compact[i + 1] == ']')) {
          out += compact[++i];  // empty object or array stays on one line
        } else {
          ++depth;
          newline();
        }
        break;
      case '}':
      case ']':
        --depth;
        newline();
        out += c;
        break;
      case ',':
        out += c;
        newline();
        break;
      case ':':
        out += ": ";
        break;
      case ' ':
      case '\n':
      case '\t':
      case '\r':
        break;
      default:
        out += c;
    }
  }
  out += '\n';
  return out;
}

}  // namespace

absl::StatusOr<sph::Scene> scene_from_proto(const v1::Scene& proto) {
  Scene s;
  s.dimension = proto.dimension();
  if (!proto.has_domain()) return absl::InvalidArgumentError("domain: required");
  s.domain = from_proto(proto.domain());
  if (proto.periodic_size() > 3) {
    return absl::InvalidArgumentError(
        absl::StrCat("periodic: at most 3 entries, got ", proto.periodic_size()));
  }
  s.periodic = {};
  for (int d = 0; d < proto.periodic_size(); ++d) s.periodic[d] = proto.periodic(d);
  s.particle_spacing = proto.particle_spacing();
  s.support_factor = or_default(proto.support_factor(), kDefaultSupportFactor);
  if (!convert(proto.kernel(), &s.kernel)) return unknown_enum("kernel", proto.kernel());
  s.gravity = proto.has_gravity() ? from_proto(proto.gravity()) : kDefaultGravity;
  s.gravity_ramp_time = proto.gravity_ramp_time();
  if (absl::Status st = fluid_from_proto(proto.fluid(), &s.fluid); !st.ok()) return st;
  if (absl::Status st = time_step_from_proto(proto.time_step(), &s.time_step); !st.ok()) return st;
  if (absl::Status st = boundary_from_proto(proto.boundary(), &s.boundary); !st.ok()) return st;
  s.monitor.max_compression = or_default(proto.monitor().max_compression(), kDefaultMaxCompression);
  s.fluid_blocks.resize(proto.fluid_blocks_size());
  for (int i = 0; i < proto.fluid_blocks_size(); ++i) {
    const std::string path = absl::StrCat("fluid_blocks[", i, "]");
    if (absl::Status st = block_from_proto(proto.fluid_blocks(i), path, &s.fluid_blocks[i]);
        !st.ok()) {
      return st;
    }
  }
  s.obstacles.resize(proto.obstacles_size());
  for (int i = 0; i < proto.obstacles_size(); ++i) {
    s.obstacles[i].box = from_proto(proto.obstacles(i).box());
  }
  s.probes.resize(proto.probes_size());
  for (int i = 0; i < proto.probes_size(); ++i) {
    const std::string path = absl::StrCat("probes[", i, "]");
    if (absl::Status st = probe_from_proto(proto.probes(i), path, &s.probes[i]); !st.ok()) {
      return st;
    }
  }
  s.probe_every_steps = proto.probe_every_steps() == 0 ? 1 : proto.probe_every_steps();
  return s;
}

v1::Scene scene_to_proto(const sph::Scene& s) {
  v1::Scene p;
  p.set_dimension(s.dimension);
  to_proto(s.domain, p.mutable_domain());
  for (bool axis : s.periodic) p.add_periodic(axis);
  p.set_particle_spacing(s.particle_spacing);
  p.set_support_factor(s.support_factor);
  p.set_kernel(to_proto(s.kernel));
  to_proto(s.gravity, p.mutable_gravity());
  p.set_gravity_ramp_time(s.gravity_ramp_time);

  v1::FluidParams* f = p.mutable_fluid();
  f->set_rest_density(s.fluid.rest_density);
  f->set_eos(to_proto(s.fluid.eos));
  f->set_gamma(s.fluid.gamma);
  f->set_tait_stiffness(s.fluid.tait_stiffness);
  f->set_sound_speed(s.fluid.sound_speed);
  f->set_linear_stiffness(s.fluid.linear_stiffness);
  f->set_allow_negative_pressure(!s.fluid.clamp_negative_pressure);
  f->set_viscosity(to_proto(s.fluid.viscosity));
  f->set_kinematic_viscosity(s.fluid.kinematic_viscosity);
  f->set_alpha(s.fluid.alpha);
  f->set_beta(s.fluid.beta);
  f->set_density(to_proto(s.fluid.density));
  f->set_density_diffusion(s.fluid.density_diffusion);
  f->set_particle_shifting(s.fluid.particle_shifting);

  v1::TimeStepParams* t = p.mutable_time_step();
  t->set_mode(to_proto(s.time_step.mode));
  t->set_dt(s.time_step.dt);
  t->set_cfl(s.time_step.cfl);
  t->set_force_factor(s.time_step.force_factor);
  t->set_viscous_factor(s.time_step.viscous_factor);
  t->set_dt_min(s.time_step.dt_min);

  v1::BoundaryParams* b = p.mutable_boundary();
  b->set_walls(to_proto(s.boundary.walls));
  b->set_solid_model(to_proto(s.boundary.solid_model));
  b->set_layers(s.boundary.layers);
  b->set_reflect_damping(s.boundary.reflect_damping);
  b->set_no_slip(s.boundary.no_slip);

  p.mutable_monitor()->set_max_compression(s.monitor.max_compression);

  for (const FluidBlock& fb : s.fluid_blocks) {
    v1::FluidBlock* out = p.add_fluid_blocks();
    out->set_shape(to_proto(fb.shape));
    to_proto(fb.box, out->mutable_box());
    to_proto(fb.center, out->mutable_center());
    out->set_radius(fb.radius);
    to_proto(fb.velocity, out->mutable_velocity());
    bool uniform = true;
    for (Real g : fb.velocity_gradient) uniform = uniform && g == 0;
    if (!uniform) {
      for (Real g : fb.velocity_gradient) out->add_velocity_gradient(g);
    }
    out->set_spacing(fb.spacing);
    out->set_hydrostatic(fb.hydrostatic);
    out->set_taylor_green_speed(fb.taylor_green_speed);
    out->set_taylor_green_wavelength(fb.taylor_green_wavelength);
  }
  for (const SolidBox& ob : s.obstacles) to_proto(ob.box, p.add_obstacles()->mutable_box());
  for (const ProbeSpec& pr : s.probes) {
    v1::Probe* out = p.add_probes();
    out->set_name(pr.name);
    out->set_kind(to_proto(pr.kind));
    to_proto(pr.point, out->mutable_point());
    to_proto(pr.direction, out->mutable_direction());
  }
  p.set_probe_every_steps(s.probe_every_steps);
  return p;
}

absl::StatusOr<sph::Scene> scene_from_json(const std::string& json) {
  v1::Scene proto;
  google::protobuf::util::JsonParseOptions options;
  options.ignore_unknown_fields = false;
  const auto status = google::protobuf::util::JsonStringToMessage(json, &proto, options);
  if (!status.ok()) return absl::InvalidArgumentError(std::string(status.message()));
  return scene_from_proto(proto);
}

// Turns every -0.0 double of `m` (and its sub-messages) into +0.0. protobuf's JSON parser reads
// "-0" as the integer 0, so a scene file written with "-0" read back as another scene
// (scene_proto_fuzzer); the two zeros are the same value to every formula of a scene.
void positive_zeros(google::protobuf::Message* m) {
  const google::protobuf::Reflection* r = m->GetReflection();
  std::vector<const google::protobuf::FieldDescriptor*> fields;
  r->ListFields(*m, &fields);
  for (const google::protobuf::FieldDescriptor* f : fields) {
    if (f->cpp_type() == google::protobuf::FieldDescriptor::CPPTYPE_DOUBLE) {
      if (f->is_repeated()) {
        for (int i = 0; i < r->FieldSize(*m, f); ++i) {
          if (r->GetRepeatedDouble(*m, f, i) == 0) r->SetRepeatedDouble(m, f, i, 0.0);
        }
      } else if (r->GetDouble(*m, f) == 0) {
        r->SetDouble(m, f, 0.0);
      }
    } else if (f->cpp_type() == google::protobuf::FieldDescriptor::CPPTYPE_MESSAGE) {
      if (f->is_repeated()) {
        for (int i = 0; i < r->FieldSize(*m, f); ++i) {
          positive_zeros(r->MutableRepeatedMessage(m, f, i));
        }
      } else {
        positive_zeros(r->MutableMessage(m, f));
      }
    }
  }
}

std::string scene_to_json(const sph::Scene& scene) {
  google::protobuf::util::JsonPrintOptions options;
  options.add_whitespace = false;  // indent_json() lays it out
  options.always_print_primitive_fields = true;
  options.preserve_proto_field_names = true;
  std::string out;
  // Printing a well-formed message cannot fail.
  v1::Scene proto = scene_to_proto(scene);
  positive_zeros(&proto);
  (void)google::protobuf::util::MessageToJsonString(proto, &out, options);
  return indent_json(out);
}

}  // namespace sph::service
