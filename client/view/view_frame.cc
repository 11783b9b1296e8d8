#include "client/view/view_frame.h"

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <limits>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"

namespace sph::view {
namespace {

void put_u32(std::string* out, size_t at, uint32_t v) {
  for (int i = 0; i < 4; ++i) (*out)[at + i] = static_cast<char>((v >> (8 * i)) & 0xff);
}
void put_u64(std::string* out, size_t at, uint64_t v) {
  for (int i = 0; i < 8; ++i) (*out)[at + i] = static_cast<char>((v >> (8 * i)) & 0xff);
}
void put_f32(std::string* out, size_t at, float v) { put_u32(out, at, std::bit_cast<uint32_t>(v)); }
void put_f64(std::string* out, size_t at, double v) {
  put_u64(out, at, std::bit_cast<uint64_t>(v));
}

uint32_t clamp_u32(int64_t v) {
  return static_cast<uint32_t>(std::clamp<int64_t>(v, 0, std::numeric_limits<uint32_t>::max()));
}

}  // namespace

const std::vector<ColorField>& color_fields() {
  static const std::vector<ColorField> kFields = {
      {"speed", "m/s", v1::FIELD_VELOCITY},
      {"vx", "m/s", v1::FIELD_VELOCITY},
      {"vy", "m/s", v1::FIELD_VELOCITY},
      {"vz", "m/s", v1::FIELD_VELOCITY},
      {"density", "kg/m^3", v1::FIELD_DENSITY},
      {"pressure", "Pa", v1::FIELD_PRESSURE},
      {"id", "", v1::FIELD_ID},
      {"none", "", v1::FIELD_UNSPECIFIED},
  };
  return kFields;
}

absl::StatusOr<ColorField> find_color_field(const std::string& name) {
  std::vector<std::string> names;
  for (const ColorField& f : color_fields()) {
    if (f.name == name) return f;
    names.push_back(f.name);
  }
  return absl::InvalidArgumentError(
      absl::StrCat("--color-by: unknown field '", name, "' (", absl::StrJoin(names, ", "), ")"));
}

std::vector<float> color_values(const client::DecodedFrame& f, const ColorField& field) {
  const size_t n = static_cast<size_t>(f.num_particles);
  const size_t d = static_cast<size_t>(f.dimension);
  std::vector<float> out;
  if (field.needs == v1::FIELD_VELOCITY) {
    if (f.velocity.size() != n * d) return out;
    out.resize(n);
    const int axis = field.name == "vx" ? 0 : field.name == "vy" ? 1 : field.name == "vz" ? 2 : -1;
    for (size_t i = 0; i < n; ++i) {
      const float* v = &f.velocity[i * d];
      if (axis < 0) {
        double s = 0;
        for (size_t a = 0; a < d; ++a) s += static_cast<double>(v[a]) * v[a];
        out[i] = static_cast<float>(std::sqrt(s));
      } else {
        out[i] = static_cast<size_t>(axis) < d ? v[axis] : 0.0f;
      }
    }
  } else if (field.needs == v1::FIELD_DENSITY && f.density.size() == n) {
    out = f.density;
  } else if (field.needs == v1::FIELD_PRESSURE && f.pressure.size() == n) {
    out = f.pressure;
  } else if (field.needs == v1::FIELD_ID && f.id.size() == n) {
    out.assign(f.id.begin(), f.id.end());
  }
  return out;
}

absl::StatusOr<Range> parse_range(const std::string& text) {
  const size_t colon = text.find(':', text.empty() ? 0 : 1);  // (a leading '-' is a sign)
  const auto bad = [&] {
    return absl::InvalidArgumentError("--range: must be LO:HI with numbers LO < HI, got '" + text +
                                      "'");
  };
  if (colon == std::string::npos) return bad();
  const std::string lo_text = text.substr(0, colon), hi_text = text.substr(colon + 1);
  char* end = nullptr;
  const double lo = std::strtod(lo_text.c_str(), &end);
  if (lo_text.empty() || *end != '\0') return bad();
  const double hi = std::strtod(hi_text.c_str(), &end);
  if (hi_text.empty() || *end != '\0') return bad();
  if (!std::isfinite(lo) || !std::isfinite(hi) || !(lo < hi)) return bad();
  return Range{static_cast<float>(lo), static_cast<float>(hi)};
}

Range auto_range(const std::vector<float>& values, int64_t num_fluid) {
  std::vector<float> v;
  const size_t n = std::min(values.size(), static_cast<size_t>(std::max<int64_t>(num_fluid, 0)));
  v.reserve(n);
  for (size_t i = 0; i < n; ++i) {
    if (std::isfinite(values[i])) v.push_back(values[i]);
  }
  if (v.empty()) return Range{0, 1};
  const auto at = [&](double q) {
    const size_t k = static_cast<size_t>(std::floor(q * static_cast<double>(v.size() - 1)));
    std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(k), v.end());
    return v[k];
  };
  float lo = at(0.01), hi = at(0.99);
  if (!(hi > lo)) {
    const float c = lo;
    const float d = std::max(std::abs(c) / 100.0f, 1e-6f);
    lo = c - d;
    hi = c + d;
  }
  return Range{lo, hi};
}

absl::StatusOr<std::string> encode_message(const client::DecodedFrame& f,
                                           const std::vector<float>& values,
                                           const MessageInfo& info) {
  const size_t n = static_cast<size_t>(f.num_particles);
  const size_t d = static_cast<size_t>(f.dimension);
  if ((d != 2 && d != 3) || f.position.size() != n * d) {
    return absl::InvalidArgumentError("the frame has no positions");
  }
  if (!values.empty() && values.size() != n) {
    return absl::InvalidArgumentError(
        absl::StrCat("colour values: ", values.size(), " for ", n, " particles"));
  }
  const bool has_kind = f.kind.size() == n;
  int64_t fluid = static_cast<int64_t>(n);
  if (has_kind) fluid = std::count(f.kind.begin(), f.kind.end(), uint8_t{0});
  const size_t kind_bytes = has_kind ? (n + 3) / 4 * 4 : 0;
  // The surface: d coordinates and d indices per row, as the decoder checked them.
  const size_t nv = f.has_surface ? f.surface_vertices.size() / d : 0;
  const size_t nf = f.has_surface ? f.surface_faces.size() / d : 0;
  if (nv > std::numeric_limits<uint32_t>::max() || nf > std::numeric_limits<uint32_t>::max()) {
    return absl::InvalidArgumentError("the surface is too large for the view");
  }
  const size_t surface_bytes = f.has_surface ? 8 + 12 * nv + 4 * d * nf : 0;
  std::string out(kHeaderBytes + 12 * n + (values.empty() ? 0 : 4 * n) + kind_bytes + surface_bytes,
                  '\0');
  std::memcpy(out.data(), "SPHV", 4);
  put_u32(&out, 4, kVersion);
  put_u32(&out, 8, static_cast<uint32_t>(d));
  put_u32(&out, 12, clamp_u32(static_cast<int64_t>(n)));
  put_f64(&out, 16, f.header.time());
  put_f64(&out, 24, static_cast<double>(f.header.step()));
  put_f64(&out, 32, info.steps_per_second);
  put_f32(&out, 40, info.range.lo);
  put_f32(&out, 44, info.range.hi);
  put_u32(&out, 48,
          (values.empty() ? 0u : 1u) | (has_kind ? 2u : 0u) | (info.stepping ? 4u : 0u) |
              (f.has_surface ? 8u : 0u));
  put_u32(&out, 52, clamp_u32(fluid));
  put_u32(&out, 56,
          clamp_u32(static_cast<int64_t>(
              std::min<uint64_t>(info.frames_missed, std::numeric_limits<int64_t>::max()))));
  put_u32(&out, 60, info.sequence);
  size_t at = kHeaderBytes;
  for (size_t i = 0; i < n; ++i) {
    for (size_t a = 0; a < 3; ++a, at += 4) put_f32(&out, at, a < d ? f.position[i * d + a] : 0.0f);
  }
  for (float v : values) {
    put_f32(&out, at, v);
    at += 4;
  }
  if (has_kind) std::memcpy(out.data() + at, f.kind.data(), n);
  at += kind_bytes;
  if (f.has_surface) {
    put_u32(&out, at, static_cast<uint32_t>(nv));
    put_u32(&out, at + 4, static_cast<uint32_t>(nf));
    at += 8;
    for (size_t i = 0; i < nv; ++i) {
      for (size_t a = 0; a < 3; ++a, at += 4) {
        put_f32(&out, at, a < d ? f.surface_vertices[i * d + a] : 0.0f);
      }
    }
    for (uint32_t index : f.surface_faces) {
      put_u32(&out, at, index);
      at += 4;
    }
  }
  return out;
}

}  // namespace sph::view
