// What sphctl does with JSON text beyond protobuf's JSON mapping: finding where a file breaks
// JSON's grammar (line and column, which protobuf's parser does not say), and writing int64
// fields as numbers (the mapping writes them as strings).
#pragma once

#include <optional>
#include <string>
#include <string_view>

#include "google/protobuf/descriptor.h"

namespace sph::client {

struct JsonSyntaxError {
  int line = 0;    // 1-based
  int column = 0;  // 1-based, in bytes
  std::string what;
};

// The first place where `text` is not one JSON value (RFC 8259) with whitespace around it;
// nullopt if it is one.
std::optional<JsonSyntaxError> find_json_syntax_error(std::string_view text);

// `json`, protobuf's JSON of a message of type `type` (with proto field names), with the value
// of every int64 and uint64 field, which the mapping writes as a string ("5000"), written as a
// number (5000). Everything else is copied as it is; text that is not JSON comes back unchanged.
std::string int64_fields_as_numbers(std::string_view json,
                                    const google::protobuf::Descriptor* type);

}  // namespace sph::client
