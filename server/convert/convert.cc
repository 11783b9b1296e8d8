#include "server/convert/convert.h"

#include <google/protobuf/util/json_util.h>

#include <string>

#include "absl/status/status.h"
#include "absl/strings/str_cat.h"
#include "server/convert/proto_fields.h"
#include "server/engine/time_step.h"

namespace sph::convert {
namespace {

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

// The choices under message type `d` at `path`, depth first.
void collect_choices(const Descriptor* d, const std::string& path,
                     std::vector<v1::SceneChoice>* out) {
  for (int i = 0; i < d->field_count(); ++i) {
    const FieldDescriptor* fd = d->field(i);
    const std::string p = path.empty() ? fd->name() : absl::StrCat(path, ".", fd->name());
    if (fd->cpp_type() == FieldDescriptor::CPPTYPE_ENUM) {
      v1::SceneChoice c;
      c.set_field(p);
      for (int k = 0; k < fd->enum_type()->value_count(); ++k) {
        if (fd->enum_type()->value(k)->number() != 0) c.add_options(fd->enum_type()->value(k)->name());
      }
      out->push_back(std::move(c));
      continue;
    }
    if (fd->cpp_type() != FieldDescriptor::CPPTYPE_MESSAGE) continue;
    const Descriptor* md = fd->message_type();
    const bool choice = md->real_oneof_decl_count() == 1 && md->field_count() > 0 &&
                        md->field_count() == md->oneof_decl(0)->field_count();
    if (!choice) {
      collect_choices(md, fd->is_repeated() ? p + "[]" : p, out);
      continue;
    }
    v1::SceneChoice c;
    c.set_field(p);
    for (int k = 0; k < md->field_count(); ++k) c.add_options(md->field(k)->name());
    out->push_back(std::move(c));
    for (int k = 0; k < md->field_count(); ++k) {
      collect_choices(md->field(k)->message_type(), absl::StrCat(p, ".", md->field(k)->name()),
                      out);
    }
  }
}

}  // namespace

absl::StatusOr<Scene> scene_from_proto(const v1::Scene& proto) {
  Scene s;
  if (absl::Status st = from_proto(proto, &s); !st.ok()) return st;
  return s;
}

v1::Scene scene_to_proto(const Scene& scene) {
  v1::Scene p;
  to_proto(scene, &p);
  return p;
}

absl::StatusOr<Scene> scene_from_json(const std::string& json) {
  v1::Scene proto;
  google::protobuf::util::JsonParseOptions options;
  options.ignore_unknown_fields = false;
  const auto status = google::protobuf::util::JsonStringToMessage(json, &proto, options);
  if (!status.ok()) return absl::InvalidArgumentError(std::string(status.message()));
  return scene_from_proto(proto);
}

std::string scene_to_json(const Scene& scene) {
  google::protobuf::util::JsonPrintOptions options;
  options.add_whitespace = false;  // indent_json() lays it out
  options.always_print_primitive_fields = true;
  options.preserve_proto_field_names = true;
  std::string out;
  // Printing a well-formed message cannot fail.
  (void)google::protobuf::util::MessageToJsonString(scene_to_proto(scene), &out, options);
  return indent_json(out);
}

v1::Diagnostics to_proto(const Diagnostics& d) {
  v1::Diagnostics p;
  convert::to_proto(d, &p);
  return p;
}

v1::Diagnosis to_proto(const Diagnosis& d) {
  v1::Diagnosis p;
  convert::to_proto(d, &p);
  return p;
}

absl::Status from_proto(const v1::Diagnostics& p, Diagnostics* d) {
  return convert::from_proto<Diagnostics>(p, d, "diagnostics");
}

absl::Status from_proto(const v1::Diagnosis& p, Diagnosis* d) {
  return convert::from_proto<Diagnosis>(p, d, "diagnosis");
}

v1::DivergenceCheck to_proto(DivergenceCheck c) {
  Diagnosis d;
  d.check = c;
  return to_proto(d).check();
}

template <int Dim>
v1::CompiledFacts compiled_facts(const Model<Dim>& m, int64_t estimated_bytes) {
  v1::CompiledFacts f;
  f.set_dimension(Dim);
  f.set_num_fluid(static_cast<int64_t>(m.num_fluid()));
  f.set_num_solid(static_cast<int64_t>(m.num_solid()));
  f.set_support_radius(m.h);
  f.set_particle_spacing(m.spacing);
  f.set_particle_mass_min(m.mass_min);
  f.set_particle_mass_max(m.mass_max);
  f.set_sound_speed(m.c0);
  f.set_initial_dt(m.dt_initial);
  const bool fixed = m.time_step.mode == TimeStepMode::kFixed;
  f.set_initial_dt_reason(static_cast<v1::DtReason>(
      convert::enum_value_or_die(v1::DtReason_descriptor(), to_string(initial_dt_reason(m)))
          ->number()));
  f.set_dt_floor(fixed ? 0 : m.dt_floor);
  const Scene& s = m.scene;
  f.add_active_terms(schema::cat("kernel:", schema::choice_name(s.kernel)));
  f.add_active_terms(schema::cat("eos:", schema::choice_name(s.fluid.equation_of_state)));
  if (!std::holds_alternative<NoViscosityParams>(s.fluid.viscosity)) {
    f.add_active_terms(schema::cat("viscosity:", schema::choice_name(s.fluid.viscosity)));
  }
  if (m.terms.solids) f.add_active_terms("solids");
  if (m.terms.solid_no_slip) f.add_active_terms("solids:no_slip");
  if (m.terms.periodic) f.add_active_terms("periodic");
  if (m.terms.reflect_walls) f.add_active_terms("walls:reflect");
  if (m.terms.gravity) f.add_active_terms("gravity");
  if (m.terms.continuity) f.add_active_terms("density:continuity");
  if (m.terms.density_diffusion) f.add_active_terms("density:diffusion");
  if (m.terms.shifting) f.add_active_terms("shifting");
  if (m.terms.probes) f.add_active_terms("probes");
  f.set_estimated_bytes(estimated_bytes);
  for (const std::string& w : m.warnings) f.add_warnings(w);
  return f;
}

template v1::CompiledFacts compiled_facts<2>(const Model<2>&, int64_t);
template v1::CompiledFacts compiled_facts<3>(const Model<3>&, int64_t);

std::vector<v1::SceneChoice> scene_choices() {
  std::vector<v1::SceneChoice> out;
  collect_choices(v1::Scene::descriptor(), "", &out);
  return out;
}

}  // namespace sph::convert
