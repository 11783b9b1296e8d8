// How a scene struct lists its fields once.
//
// Every struct of the scene (scene.h) and of what the engine reports (diagnostics.h) has a
// member
//   template <class V> void visit(V& v) { v("name", &member, {.unit = "m", .range = ...}); ... }
// that names each field as the API's proto does, with its unit, allowed range and meaning. The
// defaults are the members' initialisers. Visitors walk it (in the manner of Drake's
// Serialize(Archive*)):
//   - server/convert/ converts to and from the API's protos by field name (no field is copied by
//     hand), and maps enums and choices by name;
//   - validate_fields() (validate.h) checks every field against its range, with the field path
//     in the message;
//   - the scene reference (docs/scene_reference.md) is written from it.
//
// What a field may be:
//   Real, int, int64_t, bool, std::string   scalars
//   an enum E with enum_names(E)            by name (proto enum value PREFIX_NAME)
//   a struct with visit()                   a sub-message
//   std::vector<T>                          a repeated sub-message
//   std::array<bool, N>                     a repeated bool of at most N entries (missing: false)
//   std::array<Real, N>                     a repeated double of 0 (all zero) or N entries
//   std::optional<T>                        a sub-message whose presence means "on"
//   std::variant<A, B, ...>                 a choice: each alternative a struct with
//                                           kName (and kDoc), its own fields and checks; the
//                                           first is the default. On the wire, a message of one
//                                           `oneof kind` with a field per alternative named
//                                           kName, or, when no alternative has a field, an enum
//                                           whose values are PREFIX_KNAME
// A struct may also have `void check(Checker* c) const` for rules that join several of its
// fields (validate.h calls it after the fields' own ranges).
//
// Visitors take the struct by non-const reference; a visitor that only reads (conversion to
// proto, the docs) is given a const_cast copy's address, never writes, and says so.
#pragma once

#include <cmath>
#include <cstddef>
#include <limits>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <type_traits>
#include <variant>
#include <vector>

#include "absl/strings/str_format.h"

namespace sph::schema {

// Debian's abseil has its own string_view type: absl's string functions take a std::string_view
// through this.
inline absl::string_view sv(std::string_view s) { return absl::string_view(s.data(), s.size()); }

// Strings, string views and integers joined (absl::StrCat, for the same reason, takes no
// std::string_view).
namespace internal {
inline void append(std::string* s, std::string_view a) { s->append(a); }
inline void append(std::string* s, char c) { s->push_back(c); }
template <class I>
  requires std::is_integral_v<I>
void append(std::string* s, I i) {
  s->append(std::to_string(i));
}
}  // namespace internal
template <class... A>
std::string cat(const A&... a) {
  std::string s;
  (internal::append(&s, a), ...);
  return s;
}
inline std::string join(const std::vector<std::string_view>& parts, std::string_view sep) {
  std::string s;
  for (size_t i = 0; i < parts.size(); ++i) s.append(i ? sep : "").append(parts[i]);
  return s;
}

// The values a numeric field may take: an interval, closed or open at each end. Doubles must
// also be finite (no NaN, no infinity).
struct Range {
  double lo = -std::numeric_limits<double>::infinity();
  double hi = std::numeric_limits<double>::infinity();
  bool lo_open = false, hi_open = false;

  static constexpr Range any() { return {}; }
  static constexpr Range positive() { return {.lo = 0, .lo_open = true}; }
  static constexpr Range non_negative() { return {.lo = 0}; }
  static constexpr Range at_least(double lo) { return {.lo = lo}; }
  static constexpr Range closed(double lo, double hi) { return {.lo = lo, .hi = hi}; }

  bool contains(double x) const {
    if (!std::isfinite(x)) return false;
    if (lo_open ? !(x > lo) : !(x >= lo)) return false;
    if (hi_open ? !(x < hi) : !(x <= hi)) return false;
    return true;
  }
  bool unbounded() const { return std::isinf(lo) && std::isinf(hi); }
  // "> 0", ">= 0", "[1.2, 4]", "any": for messages and the docs.
  std::string describe() const {
    if (unbounded()) return "any";
    if (std::isinf(hi)) return absl::StrFormat("%s %g", lo_open ? ">" : ">=", lo);
    if (std::isinf(lo)) return absl::StrFormat("%s %g", hi_open ? "<" : "<=", hi);
    return absl::StrFormat("%c%g, %g%c", lo_open ? '(' : '[', lo, hi, hi_open ? ')' : ']');
  }
};

// What a field is, besides its name and type.
struct Field {
  std::string_view unit = "";  // SI, e.g. "m", "m/s^2", "kg/m^3"; "" for a pure number
  Range range = Range::any();
  std::string_view doc = "";  // one line: what it means, what 0 means where 0 is special
  bool required = false;      // the API has no default for it: a scene must set it
  size_t max_items = 0;       // std::vector: at most this many (0: no limit)
  // Vec3: an axial vector (a rotation, an angular velocity): in 2D only z, the plane's normal,
  // may be non-zero (else only z must be 0).
  bool axial = false;
};

// Names of an enum's values, in the order of their numeric values 0, 1, ...: an overload
//   constexpr std::span<const std::string_view> enum_names(E)
// next to the enum (found by argument-dependent lookup). Names are lower_snake; the proto enum
// value of name n is PREFIX_N (PREFIX the enum type's name in UPPER_SNAKE).
template <class E>
concept NamedEnum = std::is_enum_v<E> && requires(E e) {
  { enum_names(e) } -> std::convertible_to<std::span<const std::string_view>>;
};

template <NamedEnum E>
std::string_view name_of(E e) {
  const std::span<const std::string_view> names = enum_names(E{});
  const auto i = static_cast<size_t>(e);
  return i < names.size() ? names[i] : std::string_view("unknown");
}

// A visitor that accepts any field: only for the Visitable concept below.
struct AnyVisitor {
  template <class T>
  void operator()(std::string_view, T*, const Field& = {}) {}
};

template <class T>
concept Visitable = requires(T& t) { t.visit(std::declval<AnyVisitor&>()); };

// A struct with rules over several fields.
template <class T, class C>
concept HasCheck = requires(const T& t, C* c) { t.check(c); };

template <class T>
struct IsVariant : std::false_type {};
template <class... A>
struct IsVariant<std::variant<A...>> : std::true_type {};

template <class T>
struct IsOptional : std::false_type {};
template <class T>
struct IsOptional<std::optional<T>> : std::true_type {};

template <class T>
struct IsVector : std::false_type {};
template <class T>
struct IsVector<std::vector<T>> : std::true_type {};

// Counts a struct's fields (a variant alternative with none maps to an enum value).
struct FieldCounter {
  int count = 0;
  template <class T>
  void operator()(std::string_view, T*, const Field& = {}) {
    ++count;
  }
};
template <class T>
int field_count() {
  FieldCounter c;
  T t{};
  t.visit(c);
  return c.count;
}
template <class Variant>
struct ChoiceTraits;
template <class... A>
struct ChoiceTraits<std::variant<A...>> {
  // Whether the choice is an enum on the wire (no alternative has a field).
  static bool is_enum() { return ((field_count<A>() == 0) && ...); }
  static std::vector<std::string_view> names() { return {A::kName...}; }
};

// Calls fn(index, Alternative*) for the alternative of `v` named `name`, emplacing it first;
// returns false when no alternative has that name.
template <class... A, class Fn>
bool emplace_by_name(std::variant<A...>* v, std::string_view name, Fn&& fn) {
  bool found = false;
  size_t i = 0;
  (
      [&] {
        if (!found && A::kName == name) {
          found = true;
          fn(i, &v->template emplace<A>());
        }
        ++i;
      }(),
      ...);
  return found;
}

// The name of the alternative `v` holds.
template <class... A>
std::string_view choice_name(const std::variant<A...>& v) {
  return std::visit([](const auto& a) { return std::decay_t<decltype(a)>::kName; }, v);
}

}  // namespace sph::schema
