// Field validation: every field of a scene against the range its visit() gives (schema.h), with
// the field's path in the message, then the structs' own rules (their check()).
//
// Messages start with the path as the API spells it, then say what is allowed and what was
// given: "fluid_blocks[1].spacing: must be >= 0 and finite, got -0.01".
#pragma once

#include <cstdint>
#include <string>
#include <string_view>
#include <type_traits>

#include "absl/status/status.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "server/engine/schema.h"
#include "server/engine/types.h"

namespace sph {

// Collects the first error; later checks are skipped once one failed. Knows the path of the
// struct being checked (Scope), so a rule names fields relative to it.
class Checker {
 public:
  explicit Checker(int dimension) : dim_(dimension) {}

  bool ok() const { return status_.ok(); }
  absl::Status status() const { return status_; }
  int dimension() const { return dim_; }

  // "fluid.viscosity.laminar" while that struct is checked; "" at the top.
  const std::string& path() const { return path_; }
  // The path of field `name` of the struct being checked (`name` may be a dotted sub-path).
  std::string field(std::string_view name) const {
    if (path_.empty()) return std::string(name);
    if (name.empty()) return path_;
    return schema::cat(path_, ".", name);
  }

  // Fails at field `name` of the struct being checked ("" = the struct itself).
  void fail(std::string_view name, std::string_view what) { fail_at(field(name), what); }
  // Fails at a field given by its full path.
  void fail_at(std::string_view path, std::string_view what) {
    if (status_.ok()) {
      status_ = absl::InvalidArgumentError(schema::cat(path, ": ", what));
    }
  }

  // A double in `r` (and finite).
  void in_range(std::string_view name, double x, const schema::Range& r) {
    if (r.contains(x)) return;
    if (r.unbounded()) return fail(name, absl::StrFormat("must be finite, got %g", x));
    if (std::isinf(r.hi)) {
      return fail(name, absl::StrFormat("must be %s and finite, got %g", r.describe(), x));
    }
    fail(name, absl::StrFormat("must be in %s, got %g", r.describe(), x));
  }
  // An integer in `r`.
  void in_range(std::string_view name, int64_t x, const schema::Range& r) {
    const double v = static_cast<double>(x);
    if (r.unbounded() || r.contains(v)) return;
    if (std::isinf(r.hi)) return fail(name, absl::StrFormat("must be %s, got %d", r.describe(), x));
    fail(name, absl::StrFormat("must be in %s, got %d", r.describe(), x));
  }

  // Enters sub-struct `name` of the struct being checked, for the scope's life.
  class Scope {
   public:
    Scope(Checker* c, std::string_view name) : c_(c), saved_(c->path_.size()) {
      c_->path_ = c_->field(name);
    }
    ~Scope() { c_->path_.resize(saved_); }
    Scope(const Scope&) = delete;
    Scope& operator=(const Scope&) = delete;

   private:
    Checker* c_;
    size_t saved_;
  };

 private:
  int dim_;
  std::string path_;
  absl::Status status_;
};

template <class T>
void validate_fields(T& t, Checker* c);

namespace internal {

// The visitor behind validate_fields().
struct FieldValidator {
  Checker* c;

  template <class T>
  void operator()(std::string_view name, T* x, const schema::Field& f = {}) {
    if (!c->ok()) return;
    if constexpr (std::is_same_v<T, Real>) {
      c->in_range(name, *x, f.range);
    } else if constexpr (std::is_same_v<T, bool> || std::is_same_v<T, std::string> ||
                         std::is_enum_v<T>) {
      // Any value of the type is allowed.
    } else if constexpr (std::is_integral_v<T>) {
      c->in_range(name, static_cast<int64_t>(*x), f.range);
    } else if constexpr (std::is_same_v<T, Vec3>) {
      for (int d = 0; d < 3; ++d) {
        const std::string axis = schema::cat(name, ".", std::string(1, "xyz"[d]));
        c->in_range(axis, (*x)[d], schema::Range::any());
      }
      if (c->ok() && c->dimension() == 2 && f.axial && (x->x != 0 || x->y != 0)) {
        c->fail(name, absl::StrFormat("in a 2D scene only z may be non-zero, got (%g, %g, %g)",
                                      x->x, x->y, x->z));
      } else if (c->ok() && c->dimension() == 2 && !f.axial && x->z != 0) {
        c->fail(schema::cat(name, ".z"), absl::StrFormat("must be 0 in a 2D scene, got %g", x->z));
      }
    } else if constexpr (schema::IsVector<T>::value) {
      if (f.max_items > 0 && x->size() > f.max_items) {
        return c->fail(name, absl::StrFormat("at most %d, got %d", f.max_items, x->size()));
      }
      for (size_t i = 0; i < x->size() && c->ok(); ++i) {
        Checker::Scope scope(c, schema::cat(name, "[", i, "]"));
        validate_fields((*x)[i], c);
      }
    } else if constexpr (schema::IsOptional<T>::value) {
      if (x->has_value()) {
        Checker::Scope scope(c, name);
        validate_fields(**x, c);
      }
    } else if constexpr (schema::IsVariant<T>::value) {
      std::visit(
          [&](auto& alternative) {
            Checker::Scope scope(c, schema::cat(name, ".", alternative.kName));
            validate_fields(alternative, c);
          },
          *x);
    } else if constexpr (schema::Visitable<T>) {
      Checker::Scope scope(c, name);
      validate_fields(*x, c);
    } else {
      // std::array<Real, N> (std::array<bool, N> has nothing to check).
      if constexpr (std::is_same_v<typename T::value_type, Real>) {
        for (size_t i = 0; i < x->size(); ++i) {
          c->in_range(schema::cat(name, "[", i, "]"), (*x)[i], f.range);
        }
      }
    }
  }
};

}  // namespace internal

// Checks every field of `t` (recursively) against its range, then `t.check(c)` where the struct
// has rules over several fields. The first failure is c->status().
template <class T>
void validate_fields(T& t, Checker* c) {
  internal::FieldValidator v{c};
  t.visit(v);
  if constexpr (schema::HasCheck<T, Checker>) {
    if (c->ok()) t.check(c);
  }
}

}  // namespace sph
