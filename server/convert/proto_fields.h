// Generic conversion between the engine's structs and the API's protos, by field name.
//
// Each engine struct names its fields once, in visit() (server/engine/schema.h), as the proto
// message names them. The visitors here walk a struct and the message's descriptor side by side
// through protobuf reflection, so no field is copied by hand:
//   - scalars, sub-messages and repeated fields by name;
//   - an enum by the names of its values: engine name "acoustic" is proto value
//     DT_REASON_ACOUSTIC (the enum type's name in UPPER_SNAKE, then the name); proto value 0
//     (UNSPECIFIED) is the engine's default;
//   - a choice (std::variant) as a message of one `oneof`, whose set field names the
//     alternative, or as an enum when no alternative has a field.
// A field the proto does not set keeps the struct's default (its initialiser), so defaults live
// in the engine's structs alone. A struct field with no proto field of its name is a broken
// build (it aborts, naming both); check_schema() finds every such mismatch in a test.
#pragma once

#include <google/protobuf/descriptor.h>
#include <google/protobuf/message.h>

#include <array>
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <type_traits>
#include <variant>
#include <vector>

#include "absl/status/status.h"
#include "server/engine/schema.h"
#include "server/engine/types.h"

namespace sph::convert {

using google::protobuf::Descriptor;
using google::protobuf::EnumDescriptor;
using google::protobuf::EnumValueDescriptor;
using google::protobuf::FieldDescriptor;
using google::protobuf::Message;
using google::protobuf::Reflection;

// "DtReason" -> "DT_REASON".
std::string upper_snake(std::string_view camel);
// The proto value name of engine name `name` in `e`: "DT_REASON_ACOUSTIC" for "acoustic".
std::string proto_value_name(const EnumDescriptor* e, std::string_view name);
// The engine name of a proto enum value ("acoustic" for DT_REASON_ACOUSTIC); "" for a value
// outside the naming rule.
std::string engine_value_name(const EnumValueDescriptor* v);
// "one of KERNEL_CUBIC_SPLINE, KERNEL_WENDLAND_C2": the enum's values but UNSPECIFIED.
std::string enum_values_list(const EnumDescriptor* e);
// The field `name` of `d`; aborts, naming both, when the proto has no such field (the engine
// struct and the proto disagree: a broken build, which check_schema() reports in tests).
const FieldDescriptor* field_or_die(const Descriptor* d, std::string_view name);
// The value of engine name `name` in `e`; aborts, naming both, when the proto has none.
const EnumValueDescriptor* enum_value_or_die(const EnumDescriptor* e, std::string_view name);
// The one oneof of a choice message; aborts when it has none or several.
const google::protobuf::OneofDescriptor* choice_oneof_or_die(const Descriptor* d);

// Reads a message into an engine struct (visit()'s fields). The first error (a required field
// not set, an enum value outside its enum, a choice that names no method, a repeated field of a
// length the struct cannot hold) is status(), its message starting with the field's path.
class FromProto {
 public:
  FromProto(const Message& m, std::string path)
      : m_(m), r_(m.GetReflection()), d_(m.GetDescriptor()), path_(std::move(path)) {}

  absl::Status status() const { return status_; }

  template <class T>
  void operator()(std::string_view name, T* x, const schema::Field& f = {});

 private:
  std::string path_of(std::string_view name) const {
    return path_.empty() ? std::string(name) : schema::cat(path_, ".", name);
  }
  void fail(const std::string& path, std::string_view what) {
    if (status_.ok()) status_ = absl::InvalidArgumentError(schema::cat(path, ": ", what));
  }
  template <class T>
  void read_message(const Message& sub, const std::string& path, T* x) {
    FromProto v(sub, path);
    x->visit(v);
    if (status_.ok()) status_ = v.status();
  }
  template <class E>
  bool read_enum(const FieldDescriptor* fd, int value, const std::string& path, E* x);
  template <class... A>
  void read_choice(const FieldDescriptor* fd, const std::string& path, const schema::Field& f,
                   std::variant<A...>* x);

  const Message& m_;
  const Reflection* r_;
  const Descriptor* d_;
  std::string path_;
  absl::Status status_;
};

// Writes an engine struct into a message: every field it names, explicitly (a set scalar is
// set even at its default), the choices' chosen alternative, -0 written as 0 (a JSON reader
// takes "-0" for the integer 0). Only reads the struct.
class ToProto {
 public:
  explicit ToProto(Message* m) : m_(m), r_(m->GetReflection()), d_(m->GetDescriptor()) {}

  template <class T>
  void operator()(std::string_view name, T* x, const schema::Field& f = {});

 private:
  template <class T>
  static void write_message(const T& x, Message* sub) {
    ToProto v(sub);
    const_cast<T&>(x).visit(v);
  }
  template <class E>
  int enum_number(const FieldDescriptor* fd, E x) const;

  Message* m_;
  const Reflection* r_;
  const Descriptor* d_;
};

// Reads `m` into `out` (which keeps its defaults where `m` sets nothing); INVALID_ARGUMENT
// whose message starts with the field path (`path` is prepended) on error.
template <class T>
absl::Status from_proto(const Message& m, T* out, std::string path = "") {
  FromProto v(m, std::move(path));
  out->visit(v);
  return v.status();
}

// Writes `in` into `m`.
template <class T>
void to_proto(const T& in, Message* m) {
  ToProto v(m);
  const_cast<T&>(in).visit(v);
}

// Whether struct T and message type `d` name the same fields, both ways, with matching kinds
// (scalar types, enums and their values, choices and their alternatives, sub-messages,
// recursively). OK or INTERNAL listing the first mismatch.
template <class T>
absl::Status check_schema(const Descriptor* d);

// ---------------------------------------------------------------------------------------------
// Implementation.

namespace internal {

template <class T>
struct IsArray : std::false_type {};
template <class T, size_t N>
struct IsArray<std::array<T, N>> : std::true_type {};

template <class T>
constexpr bool kScalar = std::is_same_v<T, Real> || std::is_same_v<T, bool> ||
                         std::is_same_v<T, int> || std::is_same_v<T, int64_t> ||
                         std::is_same_v<T, std::string>;

template <class T>
T get_scalar(const Reflection* r, const Message& m, const FieldDescriptor* fd) {
  if constexpr (std::is_same_v<T, Real>) return r->GetDouble(m, fd);
  if constexpr (std::is_same_v<T, bool>) return r->GetBool(m, fd);
  if constexpr (std::is_same_v<T, int>) return r->GetInt32(m, fd);
  if constexpr (std::is_same_v<T, int64_t>) return r->GetInt64(m, fd);
  if constexpr (std::is_same_v<T, std::string>) return r->GetString(m, fd);
}

template <class T>
void set_scalar(const Reflection* r, Message* m, const FieldDescriptor* fd, const T& x) {
  if constexpr (std::is_same_v<T, Real>) r->SetDouble(m, fd, x == 0 ? 0.0 : x);
  if constexpr (std::is_same_v<T, bool>) r->SetBool(m, fd, x);
  if constexpr (std::is_same_v<T, int>) r->SetInt32(m, fd, x);
  if constexpr (std::is_same_v<T, int64_t>) r->SetInt64(m, fd, x);
  if constexpr (std::is_same_v<T, std::string>) r->SetString(m, fd, x);
}

template <class T>
constexpr FieldDescriptor::CppType cpp_type() {
  if constexpr (std::is_same_v<T, Real>) return FieldDescriptor::CPPTYPE_DOUBLE;
  if constexpr (std::is_same_v<T, bool>) return FieldDescriptor::CPPTYPE_BOOL;
  if constexpr (std::is_same_v<T, int>) return FieldDescriptor::CPPTYPE_INT32;
  if constexpr (std::is_same_v<T, int64_t>) return FieldDescriptor::CPPTYPE_INT64;
  if constexpr (std::is_same_v<T, std::string>) return FieldDescriptor::CPPTYPE_STRING;
  return FieldDescriptor::CPPTYPE_MESSAGE;
}

// The index of `name` in `names`, or -1.
inline int index_of(std::span<const std::string_view> names, std::string_view name) {
  for (size_t i = 0; i < names.size(); ++i) {
    if (names[i] == name) return static_cast<int>(i);
  }
  return -1;
}

}  // namespace internal

template <class E>
bool FromProto::read_enum(const FieldDescriptor* fd, int value, const std::string& path, E* x) {
  const EnumValueDescriptor* ev = fd->enum_type()->FindValueByNumber(value);
  if (ev == nullptr) {
    fail(path, schema::cat("unknown value ", value, "; ", enum_values_list(fd->enum_type())));
    return false;
  }
  const int i = internal::index_of(enum_names(E{}), engine_value_name(ev));
  if (i < 0) {
    fail(path, schema::cat(ev->name(), " is not supported by this server; ",
                            enum_values_list(fd->enum_type())));
    return false;
  }
  *x = static_cast<E>(i);
  return true;
}

template <class... A>
void FromProto::read_choice(const FieldDescriptor* fd, const std::string& path,
                            const schema::Field& f, std::variant<A...>* x) {
  const std::vector<std::string_view> names = schema::ChoiceTraits<std::variant<A...>>::names();
  if (fd->cpp_type() == FieldDescriptor::CPPTYPE_ENUM) {
    const int value = r_->GetEnumValue(m_, fd);
    if (value == 0) {
      if (f.required) fail(path, schema::cat("required: ", enum_values_list(fd->enum_type())));
      return;
    }
    const EnumValueDescriptor* ev = fd->enum_type()->FindValueByNumber(value);
    if (ev == nullptr) {
      return fail(path,
                  schema::cat("unknown value ", value, "; ", enum_values_list(fd->enum_type())));
    }
    if (!schema::emplace_by_name(x, engine_value_name(ev), [](size_t, auto*) {})) {
      fail(path, schema::cat(ev->name(), " is not supported by this server; ",
                              enum_values_list(fd->enum_type())));
    }
    return;
  }
  if (!r_->HasField(m_, fd)) {
    if (f.required) fail(path, schema::cat("required: one of ", schema::join(names, ", ")));
    return;
  }
  const Message& choice = r_->GetMessage(m_, fd);
  const Reflection* cr = choice.GetReflection();
  const FieldDescriptor* set =
      cr->GetOneofFieldDescriptor(choice, choice_oneof_or_die(choice.GetDescriptor()));
  if (set == nullptr) {
    return fail(path, schema::cat("name one of ", schema::join(names, ", ")));
  }
  const std::string alt_path = schema::cat(path, ".", set->name());
  const bool known = schema::emplace_by_name(x, set->name(), [&](size_t, auto* alternative) {
    read_message(cr->GetMessage(choice, set), alt_path, alternative);
  });
  if (!known) fail(path, schema::cat(set->name(), " is not supported by this server"));
}

template <class T>
void FromProto::operator()(std::string_view name, T* x, const schema::Field& f) {
  if (!status_.ok()) return;
  const FieldDescriptor* fd = field_or_die(d_, name);
  const std::string path = path_of(name);
  if constexpr (internal::kScalar<T>) {
    if (fd->has_presence() && !r_->HasField(m_, fd)) {
      if (f.required) fail(path, "required");
      return;
    }
    *x = internal::get_scalar<T>(r_, m_, fd);
  } else if constexpr (std::is_enum_v<T>) {
    const int value = r_->GetEnumValue(m_, fd);
    if (value == 0) {
      if (f.required) fail(path, schema::cat("required: ", enum_values_list(fd->enum_type())));
      return;
    }
    read_enum(fd, value, path, x);
  } else if constexpr (schema::IsVector<T>::value) {
    const int n = r_->FieldSize(m_, fd);
    x->clear();
    x->resize(n);
    for (int i = 0; i < n && status_.ok(); ++i) {
      read_message(r_->GetRepeatedMessage(m_, fd, i), schema::cat(path, "[", i, "]"), &(*x)[i]);
    }
  } else if constexpr (internal::IsArray<T>::value) {
    using V = typename T::value_type;
    const int n = r_->FieldSize(m_, fd);
    const int size = static_cast<int>(x->size());
    *x = T{};
    if constexpr (std::is_same_v<V, bool>) {
      if (n > size) return fail(path, schema::cat("at most ", size, " entries, got ", n));
      for (int i = 0; i < n; ++i) (*x)[i] = r_->GetRepeatedBool(m_, fd, i);
    } else {
      if (n != 0 && n != size) {
        return fail(path, schema::cat("needs 0 or ", size, " values, got ", n));
      }
      for (int i = 0; i < n; ++i) (*x)[i] = r_->GetRepeatedDouble(m_, fd, i);
    }
  } else if constexpr (schema::IsOptional<T>::value) {
    if (!r_->HasField(m_, fd)) {
      x->reset();
      return;
    }
    x->emplace();
    read_message(r_->GetMessage(m_, fd), path, &**x);
  } else if constexpr (schema::IsVariant<T>::value) {
    read_choice(fd, path, f, x);
  } else {
    static_assert(schema::Visitable<T>, "a field of a type the converter does not know");
    if (!r_->HasField(m_, fd)) {
      if (f.required) fail(path, "required");
      return;
    }
    read_message(r_->GetMessage(m_, fd), path, x);
  }
}

template <class E>
int ToProto::enum_number(const FieldDescriptor* fd, E x) const {
  const std::string_view name = schema::name_of(x);
  const EnumValueDescriptor* ev =
      fd->enum_type()->FindValueByName(proto_value_name(fd->enum_type(), name));
  if (ev != nullptr) return ev->number();
  // An engine default with no proto value of its own (DivergenceCheck::kNone) is UNSPECIFIED.
  if (static_cast<int>(x) == 0) return 0;
  return enum_value_or_die(fd->enum_type(), name)->number();
}

template <class T>
void ToProto::operator()(std::string_view name, T* x, const schema::Field&) {
  const FieldDescriptor* fd = field_or_die(d_, name);
  if constexpr (internal::kScalar<T>) {
    internal::set_scalar<T>(r_, m_, fd, *x);
  } else if constexpr (std::is_enum_v<T>) {
    r_->SetEnumValue(m_, fd, enum_number(fd, *x));
  } else if constexpr (schema::IsVector<T>::value) {
    r_->ClearField(m_, fd);
    for (const auto& item : *x) write_message(item, r_->AddMessage(m_, fd));
  } else if constexpr (internal::IsArray<T>::value) {
    using V = typename T::value_type;
    r_->ClearField(m_, fd);
    if constexpr (std::is_same_v<V, bool>) {
      for (bool b : *x) r_->AddBool(m_, fd, b);
    } else {
      bool any = false;
      for (V v : *x) any = any || v != 0;
      if (any) {
        for (V v : *x) r_->AddDouble(m_, fd, v == 0 ? 0.0 : v);
      }
    }
  } else if constexpr (schema::IsOptional<T>::value) {
    if (x->has_value()) {
      write_message(**x, r_->MutableMessage(m_, fd));
    } else {
      r_->ClearField(m_, fd);
    }
  } else if constexpr (schema::IsVariant<T>::value) {
    const std::string_view chosen = schema::choice_name(*x);
    if (fd->cpp_type() == FieldDescriptor::CPPTYPE_ENUM) {
      r_->SetEnumValue(m_, fd, enum_value_or_die(fd->enum_type(), chosen)->number());
      return;
    }
    Message* choice = r_->MutableMessage(m_, fd);
    const FieldDescriptor* alt = field_or_die(choice->GetDescriptor(), chosen);
    std::visit(
        [&](const auto& a) { write_message(a, choice->GetReflection()->MutableMessage(choice, alt)); },
        *x);
  } else {
    static_assert(schema::Visitable<T>, "a field of a type the converter does not know");
    write_message(*x, r_->MutableMessage(m_, fd));
  }
}

namespace internal {

// The visitor behind check_schema(): compares one struct's fields with one message type.
class SchemaChecker {
 public:
  explicit SchemaChecker(const Descriptor* d, std::string path) : d_(d), path_(std::move(path)) {}
  absl::Status status() const { return status_; }
  const std::vector<std::string>& seen() const { return seen_; }

  template <class T>
  void operator()(std::string_view name, T*, const schema::Field& = {});

 private:
  void fail(std::string_view what) {
    if (status_.ok()) status_ = absl::InternalError(schema::cat(path_, ": ", what));
  }
  template <class E>
  void check_enum(const std::string& path, const EnumDescriptor* e);
  template <class... A>
  void check_choice(const std::string& path, const FieldDescriptor* fd, std::variant<A...>*);

  const Descriptor* d_;
  std::string path_;
  std::vector<std::string> seen_;
  absl::Status status_;
};

template <class T>
absl::Status check_struct(const Descriptor* d, const std::string& path) {
  SchemaChecker c(d, path);
  T t{};
  t.visit(c);
  if (!c.status().ok()) return c.status();
  for (int i = 0; i < d->field_count(); ++i) {
    const std::string& name = d->field(i)->name();
    bool found = false;
    for (const std::string& s : c.seen()) found = found || s == name;
    if (!found) {
      return absl::InternalError(schema::cat(path, ": proto field ", d->full_name(), ".", name,
                                              " has no engine field of that name"));
    }
  }
  return absl::OkStatus();
}

template <class E>
void SchemaChecker::check_enum(const std::string& path, const EnumDescriptor* e) {
  const std::span<const std::string_view> names = enum_names(E{});
  for (size_t i = 0; i < names.size(); ++i) {
    if (e->FindValueByName(proto_value_name(e, names[i])) == nullptr && i != 0) {
      return fail(schema::cat(path, ": engine value ", names[i], " has no proto value ",
                               proto_value_name(e, names[i])));
    }
  }
  for (int i = 0; i < e->value_count(); ++i) {
    if (e->value(i)->number() == 0) continue;
    if (index_of(names, engine_value_name(e->value(i))) < 0) {
      return fail(schema::cat(path, ": proto value ", e->value(i)->name(), " has no engine value"));
    }
  }
}

template <class... A>
void SchemaChecker::check_choice(const std::string& path, const FieldDescriptor* fd,
                                 std::variant<A...>*) {
  const std::vector<std::string_view> names = schema::ChoiceTraits<std::variant<A...>>::names();
  if (fd->cpp_type() == FieldDescriptor::CPPTYPE_ENUM) {
    if (!schema::ChoiceTraits<std::variant<A...>>::is_enum()) {
      return fail(schema::cat(path, ": an enum, but an alternative has fields"));
    }
    const EnumDescriptor* e = fd->enum_type();
    for (std::string_view n : names) {
      if (e->FindValueByName(proto_value_name(e, n)) == nullptr) {
        return fail(schema::cat(path, ": alternative ", n, " has no proto value ",
                                 proto_value_name(e, n)));
      }
    }
    for (int i = 0; i < e->value_count(); ++i) {
      if (e->value(i)->number() == 0) continue;
      bool found = false;
      for (std::string_view n : names) found = found || n == engine_value_name(e->value(i));
      if (!found) {
        return fail(schema::cat(path, ": proto value ", e->value(i)->name(),
                                 " has no engine alternative"));
      }
    }
    return;
  }
  if (fd->cpp_type() != FieldDescriptor::CPPTYPE_MESSAGE || fd->is_repeated()) {
    return fail(schema::cat(path, ": a choice needs a message of one oneof, or an enum"));
  }
  const Descriptor* cd = fd->message_type();
  if (cd->real_oneof_decl_count() != 1 || cd->field_count() != cd->oneof_decl(0)->field_count()) {
    return fail(schema::cat(path, ": ", cd->full_name(), " must hold exactly one oneof"));
  }
  if (cd->field_count() != static_cast<int>(names.size())) {
    return fail(schema::cat(path, ": ", cd->full_name(), " has ", cd->field_count(),
                             " alternatives, the engine ", names.size()));
  }
  (
      [&] {
        if (!status_.ok()) return;
        const FieldDescriptor* alt = cd->FindFieldByName(std::string(A::kName));
        if (alt == nullptr || alt->cpp_type() != FieldDescriptor::CPPTYPE_MESSAGE) {
          return fail(schema::cat(path, ": alternative ", A::kName, " is not a message field of ",
                                   cd->full_name()));
        }
        if (absl::Status st = check_struct<A>(alt->message_type(), schema::cat(path, ".", A::kName));
            !st.ok()) {
          status_ = st;
        }
      }(),
      ...);
}

template <class T>
void SchemaChecker::operator()(std::string_view name, T*, const schema::Field&) {
  if (!status_.ok()) return;
  seen_.emplace_back(name);
  const FieldDescriptor* fd = d_->FindFieldByName(std::string(name));
  const std::string path = path_.empty() ? std::string(name) : schema::cat(path_, ".", name);
  if (fd == nullptr) {
    return fail(schema::cat("engine field ", name, " has no proto field in ", d_->full_name()));
  }
  if constexpr (kScalar<T>) {
    if (fd->is_repeated() || fd->cpp_type() != cpp_type<T>()) {
      return fail(schema::cat(path, ": type differs from the proto's ", fd->type_name()));
    }
  } else if constexpr (std::is_enum_v<T>) {
    if (fd->cpp_type() != FieldDescriptor::CPPTYPE_ENUM) return fail(path + ": not an enum");
    check_enum<T>(path, fd->enum_type());
  } else if constexpr (schema::IsVector<T>::value) {
    if (!fd->is_repeated() || fd->cpp_type() != FieldDescriptor::CPPTYPE_MESSAGE) {
      return fail(path + ": not a repeated message");
    }
    if (absl::Status st = check_struct<typename T::value_type>(fd->message_type(), path); !st.ok()) {
      status_ = st;
    }
  } else if constexpr (IsArray<T>::value) {
    using V = typename T::value_type;
    if (!fd->is_repeated() || fd->cpp_type() != cpp_type<V>()) {
      return fail(path + ": not a repeated scalar of the same type");
    }
  } else if constexpr (schema::IsOptional<T>::value) {
    if (fd->is_repeated() || fd->cpp_type() != FieldDescriptor::CPPTYPE_MESSAGE) {
      return fail(path + ": not a message");
    }
    if (absl::Status st = check_struct<typename T::value_type>(fd->message_type(), path); !st.ok()) {
      status_ = st;
    }
  } else if constexpr (schema::IsVariant<T>::value) {
    check_choice(path, fd, static_cast<T*>(nullptr));
  } else {
    if (fd->is_repeated() || fd->cpp_type() != FieldDescriptor::CPPTYPE_MESSAGE) {
      return fail(path + ": not a message");
    }
    if (absl::Status st = check_struct<T>(fd->message_type(), path); !st.ok()) status_ = st;
  }
}

}  // namespace internal

template <class T>
absl::Status check_schema(const Descriptor* d) {
  return internal::check_struct<T>(d, "");
}

}  // namespace sph::convert
