#include "server/convert/proto_fields.h"

#include <cctype>
#include <cstdio>
#include <cstdlib>

#include "absl/strings/ascii.h"
#include "absl/strings/match.h"
#include "absl/strings/str_join.h"

namespace sph::convert {

std::string upper_snake(std::string_view camel) {
  std::string out;
  for (size_t i = 0; i < camel.size(); ++i) {
    const char c = camel[i];
    if (std::isupper(static_cast<unsigned char>(c)) && i > 0) out += '_';
    out += static_cast<char>(std::toupper(static_cast<unsigned char>(c)));
  }
  return out;
}

std::string proto_value_name(const EnumDescriptor* e, std::string_view name) {
  return schema::cat(upper_snake(e->name()), "_", absl::AsciiStrToUpper(std::string(name)));
}

std::string engine_value_name(const EnumValueDescriptor* v) {
  const std::string prefix = upper_snake(v->type()->name()) + "_";
  if (!absl::StartsWith(v->name(), prefix)) return "";
  return absl::AsciiStrToLower(v->name().substr(prefix.size()));
}

std::string enum_values_list(const EnumDescriptor* e) {
  std::vector<std::string> names;
  for (int i = 0; i < e->value_count(); ++i) {
    if (e->value(i)->number() != 0) names.push_back(e->value(i)->name());
  }
  return "one of " + absl::StrJoin(names, ", ");
}

const FieldDescriptor* field_or_die(const Descriptor* d, std::string_view name) {
  const FieldDescriptor* fd = d->FindFieldByName(std::string(name));
  if (fd == nullptr) {
    std::fprintf(stderr,
                 "proto_fields: the engine names field \"%.*s\", which %s does not have (the "
                 "engine struct and the proto disagree)\n",
                 static_cast<int>(name.size()), name.data(), d->full_name().c_str());
    std::abort();
  }
  return fd;
}

const EnumValueDescriptor* enum_value_or_die(const EnumDescriptor* e, std::string_view name) {
  const EnumValueDescriptor* v = e->FindValueByName(proto_value_name(e, name));
  if (v == nullptr) {
    std::fprintf(stderr, "proto_fields: enum %s has no value %s for the engine's \"%.*s\"\n",
                 e->full_name().c_str(), proto_value_name(e, name).c_str(),
                 static_cast<int>(name.size()), name.data());
    std::abort();
  }
  return v;
}

const google::protobuf::OneofDescriptor* choice_oneof_or_die(const Descriptor* d) {
  if (d->real_oneof_decl_count() != 1) {
    std::fprintf(stderr, "proto_fields: choice message %s must hold exactly one oneof\n",
                 d->full_name().c_str());
    std::abort();
  }
  return d->oneof_decl(0);
}

}  // namespace sph::convert
