// sph_scene_reference: writes the scene field reference (docs/scene_reference.md) to stdout,
// from the one place each field is defined: its struct's visit() in server/engine/scene.h and
// terms/ (name, unit, range, meaning; the default is the member's initialiser) and the proto's
// descriptors (the wire type). tests/convert checks that the committed file is what this writes.
#include <cctype>
#include <cstdio>
#include <functional>
#include <string>
#include <vector>

#include "absl/strings/str_format.h"
#include "absl/strings/str_join.h"
#include "server/convert/proto_fields.h"
#include "server/engine/scene.h"
#include "sph/v1/scene.pb.h"

namespace sph::convert {
namespace {

std::string format_real(Real x) { return absl::StrFormat("%g", x); }

template <class T>
std::string default_of(const T& x) {
  if constexpr (std::is_same_v<T, Real>) {
    return format_real(x);
  } else if constexpr (std::is_same_v<T, bool>) {
    return x ? "true" : "false";
  } else if constexpr (std::is_same_v<T, std::string>) {
    return x.empty() ? "\"\"" : "\"" + x + "\"";
  } else if constexpr (std::is_enum_v<T>) {
    return std::string(schema::name_of(x));
  } else if constexpr (std::is_arithmetic_v<T>) {
    return std::to_string(x);
  } else if constexpr (std::is_same_v<T, Vec3>) {
    return absl::StrFormat("(%g, %g, %g)", x.x, x.y, x.z);
  } else if constexpr (schema::IsVector<T>::value) {
    return "empty";
  } else if constexpr (schema::IsOptional<T>::value) {
    return "not set";
  } else if constexpr (schema::IsVariant<T>::value) {
    return std::string(schema::choice_name(x));
  } else if constexpr (internal::IsArray<T>::value) {
    if constexpr (std::is_same_v<typename T::value_type, bool>) {
      std::vector<std::string> v;
      for (bool b : x) v.push_back(b ? "true" : "false");
      return absl::StrJoin(v, ", ");
    } else {
      return "none";
    }
  } else {
    return "";
  }
}

// The wire type as a reader of the proto sees it.
std::string wire_type(const FieldDescriptor* fd) {
  std::string t;
  switch (fd->cpp_type()) {
    case FieldDescriptor::CPPTYPE_MESSAGE:
      t = fd->message_type()->name();
      break;
    case FieldDescriptor::CPPTYPE_ENUM:
      t = "enum " + fd->enum_type()->name();
      break;
    default:
      t = fd->type_name();
  }
  return fd->is_repeated() ? "repeated " + t : t;
}

std::string escape(std::string_view s) {
  std::string out;
  for (char c : s) {
    if (c == '|') out += "\\|";
    else out += c;
  }
  return out;
}

// Writes one message's table, and queues the sections of the messages it holds.
class ReferenceWriter {
 public:
  ReferenceWriter(const Descriptor* d, std::string path,
                  std::vector<std::function<void()>>* later, std::string* out)
      : d_(d), path_(std::move(path)), later_(later), out_(out) {}

  template <class T>
  void operator()(std::string_view name, T* x, const schema::Field& f = {}) {
    const FieldDescriptor* fd = field_or_die(d_, name);
    const std::string path = path_.empty() ? std::string(name) : schema::cat(path_, ".", name);
    std::string allowed, meaning(f.doc);
    if constexpr (std::is_same_v<T, Real>) {
      allowed = f.range.unbounded() ? "finite" : f.range.describe();
    } else if constexpr (std::is_integral_v<T> && !std::is_same_v<T, bool>) {
      allowed = f.range.unbounded() ? "any" : f.range.describe();
    } else if constexpr (std::is_same_v<T, Vec3>) {
      allowed = "finite";
    }
    if (f.max_items > 0) allowed = absl::StrFormat("at most %d", f.max_items);
    if constexpr (schema::IsVariant<T>::value) {
      const std::vector<std::string_view> names = schema::ChoiceTraits<T>::names();
      std::vector<std::string> shown;
      for (std::string_view n : names) {
        shown.push_back(fd->cpp_type() == FieldDescriptor::CPPTYPE_ENUM
                            ? proto_value_name(fd->enum_type(), n)
                            : absl::StrFormat("[`%s`](#%s)", n, anchor(schema::cat(path, ".", n))));
      }
      allowed = "one of " + absl::StrJoin(shown, ", ");
      queue_choice(path, fd, x);
    } else if constexpr (schema::IsVector<T>::value) {
      queue_struct<typename T::value_type>(path + "[]", fd->message_type());
      meaning += absl::StrFormat(" ([fields](#%s))", anchor(path + "[]"));
    } else if constexpr (schema::IsOptional<T>::value) {
      queue_struct<typename T::value_type>(path, fd->message_type());
      meaning += absl::StrFormat(" ([fields](#%s))", anchor(path));
    } else if constexpr (schema::Visitable<T> && !std::is_same_v<T, Vec3>) {
      queue_struct<T>(path, fd->message_type());
      meaning += absl::StrFormat(" ([fields](#%s))", anchor(path));
    }
    std::string def = f.required ? "required" : default_of(*x);
    if constexpr (schema::IsVariant<T>::value) {
      if (fd->cpp_type() == FieldDescriptor::CPPTYPE_ENUM && !f.required) {
        def = proto_value_name(fd->enum_type(), schema::choice_name(*x));
      }
    }
    if constexpr (schema::Visitable<T> && !std::is_same_v<T, Vec3> &&
                  !schema::IsVariant<T>::value) {
      def = f.required ? "required" : "";
    }
    *out_ += absl::StrFormat("| `%s` | %s | %s | %s | %s | %s |\n", name, wire_type(fd),
                             f.unit.empty() ? "" : std::string(f.unit), escape(def),
                             escape(allowed), escape(meaning));
  }

  template <class T>
  static void write_struct(const Descriptor* d, const std::string& path, const std::string& title,
                           std::vector<std::function<void()>>* later, std::string* out) {
    *out += absl::StrFormat("\n### `%s`\n\n%s\n\n", path.empty() ? "Scene" : path, title);
    T t{};
    if (schema::field_count<T>() == 0) {
      *out += "No fields.\n";
      return;
    }
    *out += "| field | type | unit | default | allowed | meaning |\n";
    *out += "|---|---|---|---|---|---|\n";
    ReferenceWriter w(d, path, later, out);
    t.visit(w);
  }

  static std::string anchor(const std::string& path) {
    std::string a;
    for (char c : path) {
      if (std::isalnum(static_cast<unsigned char>(c)) || c == '_' || c == '-') {
        a += static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
      }
    }
    return a;
  }

 private:
  template <class T>
  void queue_struct(const std::string& path, const Descriptor* d) {
    std::string* out = out_;
    std::vector<std::function<void()>>* later = later_;
    later_->push_back([=] {
      write_struct<T>(d, path, absl::StrFormat("A %s.", d->name()), later, out);
    });
  }
  template <class... A>
  void queue_choice(const std::string& path, const FieldDescriptor* fd, std::variant<A...>*) {
    if (fd->cpp_type() == FieldDescriptor::CPPTYPE_ENUM) {
      std::string* out = out_;
      later_->push_back([=] {
        *out += absl::StrFormat("\n### `%s`\n\nenum %s:\n\n| value | meaning |\n|---|---|\n",
                                path, fd->enum_type()->name());
        ((*out += absl::StrFormat("| %s | %s |\n", proto_value_name(fd->enum_type(), A::kName),
                                  escape(A::kDoc))),
         ...);
      });
      return;
    }
    const Descriptor* cd = fd->message_type();
    (
        [&] {
          const std::string p = schema::cat(path, ".", A::kName);
          std::string* out = out_;
          std::vector<std::function<void()>>* later = later_;
          const Descriptor* ad = cd->FindFieldByName(std::string(A::kName))->message_type();
          later_->push_back([=] {
            write_struct<A>(ad, p, absl::StrFormat("%s (%s): %s.", A::kName, ad->name(), A::kDoc),
                            later, out);
          });
        }(),
        ...);
  }

  const Descriptor* d_;
  std::string path_;
  std::vector<std::function<void()>>* later_;
  std::string* out_;
};

std::string reference() {
  std::string out =
      "# Scene reference\n\n"
      "<!-- Generated by build/bin/sph_scene_reference from server/engine/scene.h, "
      "server/engine/terms/ and proto/sph/v1/scene.proto; do not edit by hand: "
      "`build/bin/sph_scene_reference > docs/scene_reference.md`. -->\n\n"
      "Every field of `sph.v1.Scene` (proto/sph/v1/scene.proto), as a scene file writes it in "
      "the proto's JSON mapping. A field a scene does not set takes the default listed here; a "
      "field it sets, 0 included, is the scene's own. A choice between methods is a message that "
      "names one method, with that method's own parameters: `\"viscosity\": {\"laminar\": "
      "{\"kinematic_viscosity\": 1e-6}}`. Units are SI; `allowed` is checked when the scene is "
      "compiled, and an error names the field's path (e.g. "
      "`fluid.viscosity.laminar.kinematic_viscosity`). In 2D scenes every z component must be 0.\n";
  std::vector<std::function<void()>> later;
  ReferenceWriter::write_struct<Scene>(v1::Scene::descriptor(), "", "The scene (Scene).", &later,
                                       &out);
  for (size_t i = 0; i < later.size(); ++i) {
    const std::function<void()> section = later[i];  // a copy: running it may grow `later`
    section();
  }
  return out;
}

}  // namespace
}  // namespace sph::convert

int main() {
  const std::string text = sph::convert::reference();
  std::fwrite(text.data(), 1, text.size(), stdout);
  return 0;
}
