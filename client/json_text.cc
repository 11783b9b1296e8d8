#include "client/json_text.h"

#include <algorithm>
#include <cctype>

namespace sph::client {
namespace {

namespace pb = google::protobuf;

// Where a value sits in a message, for int64_fields_as_numbers: the message type of an object,
// or the field whose value (element: one element of it, or a map's value) it is. Empty when
// unknown, or when not rewriting.
struct Where {
  const pb::Descriptor* message = nullptr;
  const pb::FieldDescriptor* field = nullptr;
  bool element = false;

  bool single() const { return field != nullptr && (element || !field->is_repeated()); }
  bool is_int64() const {
    return single() && (field->cpp_type() == pb::FieldDescriptor::CPPTYPE_INT64 ||
                        field->cpp_type() == pb::FieldDescriptor::CPPTYPE_UINT64);
  }
  // The place of member `key` of an object here.
  Where member(std::string_view key) const {
    if (field != nullptr && field->is_map() && !element) {
      return {nullptr, field->message_type()->map_value(), true};
    }
    const pb::Descriptor* m = message;
    if (single() && field->cpp_type() == pb::FieldDescriptor::CPPTYPE_MESSAGE) {
      m = field->message_type();
    }
    return m != nullptr ? Where{nullptr, m->FindFieldByName(std::string(key)), false} : Where{};
  }
  Where item() const {
    return field != nullptr && field->is_repeated() && !element ? Where{nullptr, field, true}
                                                                : Where{};
  }
};

// A recursive-descent JSON parser that copies what it reads to `out` (when not null), with
// int64 strings unquoted where `Where` says so.
class Parser {
 public:
  Parser(std::string_view s, std::string* out) : s_(s), out_(out) {}

  bool document(const Where& where) {
    space();
    if (!value(where, 0)) return false;
    space();
    return at_end() || fail("text after the JSON value");
  }
  size_t offset() const { return fail_at_; }
  const std::string& what() const { return what_; }

 private:
  static constexpr int kMaxDepth = 500;

  bool at_end() const { return i_ >= s_.size(); }
  char peek() const { return at_end() ? '\0' : s_[i_]; }
  bool fail(std::string what) {
    fail_at_ = std::min(i_, s_.size());
    what_ = std::move(what);
    return false;
  }
  void copy(size_t from) {
    if (out_ != nullptr) out_->append(s_.substr(from, i_ - from));
  }
  void space() {
    const size_t from = i_;
    while (!at_end() && (s_[i_] == ' ' || s_[i_] == '\t' || s_[i_] == '\n' || s_[i_] == '\r')) {
      ++i_;
    }
    copy(from);
  }
  bool expect(char c, const char* what) {
    if (peek() != c) return fail(what);
    ++i_;
    if (out_ != nullptr) out_->push_back(c);
    return true;
  }

  bool value(const Where& where, int depth) {
    if (depth > kMaxDepth) return fail("nested too deep");
    switch (peek()) {
      case '{':
        return object(where, depth);
      case '[':
        return array(where, depth);
      case '"':
        return string_value(where);
      case 't':
        return literal("true");
      case 'f':
        return literal("false");
      case 'n':
        return literal("null");
      default:
        if (peek() == '-' || std::isdigit(static_cast<unsigned char>(peek()))) return number();
        if (at_end()) return fail("the text ends where a value should be");
        return fail(std::string("expected a value, found '") + peek() + "'");
    }
  }

  bool object(const Where& where, int depth) {
    expect('{', "");
    space();
    if (peek() == '}') return expect('}', "");
    while (true) {
      if (peek() != '"') return fail("expected a member name in double quotes");
      std::string_view key;
      if (!string_token(&key, true)) return false;
      space();
      if (!expect(':', "expected ':' after the member name")) return false;
      space();
      if (!value(where.member(key), depth + 1)) return false;
      space();
      if (peek() == ',') {
        expect(',', "");
        space();
        continue;
      }
      return expect('}', "expected ',' or '}' after an object member");
    }
  }

  bool array(const Where& where, int depth) {
    expect('[', "");
    space();
    if (peek() == ']') return expect(']', "");
    while (true) {
      if (!value(where.item(), depth + 1)) return false;
      space();
      if (peek() == ',') {
        expect(',', "");
        space();
        continue;
      }
      return expect(']', "expected ',' or ']' after an array element");
    }
  }

  // A string; its raw contents (between the quotes, escapes as written) in *raw.
  bool string_token(std::string_view* raw, bool copy_out) {
    const size_t from = i_;
    ++i_;  // the opening quote
    while (true) {
      if (at_end()) {
        i_ = from;
        return fail("a string that never ends (no closing '\"')");
      }
      const unsigned char c = static_cast<unsigned char>(s_[i_]);
      if (c == '"') break;
      if (c < 0x20) return fail("a control character inside a string (write \\n, \\t, ...)");
      if (c == '\\') {
        ++i_;
        const char e = peek();
        if (e == 'u') {
          for (int k = 1; k <= 4; ++k) {
            if (i_ + k >= s_.size() || !std::isxdigit(static_cast<unsigned char>(s_[i_ + k]))) {
              return fail("\\u needs four hex digits");
            }
          }
          i_ += 4;
        } else if (std::string_view("\"\\/bfnrt").find(e) == std::string_view::npos || at_end()) {
          return fail("an unknown escape in a string");
        }
      }
      ++i_;
    }
    ++i_;  // the closing quote
    *raw = s_.substr(from + 1, i_ - from - 2);
    if (copy_out) copy(from);
    return true;
  }

  bool string_value(const Where& where) {
    std::string_view raw;
    if (!string_token(&raw, false)) return false;
    const bool integer =
        !raw.empty() && raw.size() < 24 &&
        std::all_of(raw.begin() + (raw[0] == '-' ? 1 : 0), raw.end(),
                    [](char c) { return std::isdigit(static_cast<unsigned char>(c)); }) &&
        raw != "-";
    if (out_ != nullptr) {
      if (where.is_int64() && integer) {
        out_->append(raw);
      } else {
        out_->push_back('"');
        out_->append(raw);
        out_->push_back('"');
      }
    }
    return true;
  }

  bool literal(std::string_view word) {
    if (s_.substr(i_, word.size()) != word)
      return fail("expected a value (true, false, null, ...)");
    const size_t from = i_;
    i_ += word.size();
    copy(from);
    return true;
  }

  bool number() {
    const size_t from = i_;
    auto digits = [&] {
      const size_t d = i_;
      while (std::isdigit(static_cast<unsigned char>(peek()))) ++i_;
      return i_ > d;
    };
    if (peek() == '-') ++i_;
    if (peek() == '0') {
      ++i_;
    } else if (!digits()) {
      return fail("a number needs digits");
    }
    if (peek() == '.') {
      ++i_;
      if (!digits()) return fail("a number needs digits after its '.'");
    }
    if (peek() == 'e' || peek() == 'E') {
      ++i_;
      if (peek() == '+' || peek() == '-') ++i_;
      if (!digits()) return fail("a number needs digits in its exponent");
    }
    copy(from);
    return true;
  }

  std::string_view s_;
  std::string* out_;
  size_t i_ = 0;
  size_t fail_at_ = 0;
  std::string what_;
};

}  // namespace

std::optional<JsonSyntaxError> find_json_syntax_error(std::string_view text) {
  Parser p(text, nullptr);
  if (p.document(Where{})) return std::nullopt;
  JsonSyntaxError e;
  e.what = p.what();
  const std::string_view before = text.substr(0, p.offset());
  e.line = 1 + static_cast<int>(std::count(before.begin(), before.end(), '\n'));
  const size_t nl = before.rfind('\n');
  e.column =
      static_cast<int>(nl == std::string_view::npos ? before.size() + 1 : before.size() - nl);
  return e;
}

std::string int64_fields_as_numbers(std::string_view json, const pb::Descriptor* type) {
  std::string out;
  out.reserve(json.size());
  Parser p(json, &out);
  if (!p.document(Where{type, nullptr, false})) return std::string(json);
  return out;
}

}  // namespace sph::client
