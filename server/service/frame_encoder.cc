#include "server/service/frame_encoder.h"

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstring>
#include <limits>
#include <utility>

#include "absl/strings/str_cat.h"
#include "server/engine/check.h"
#include "server/service/frame_surface.h"

namespace sph::service {

namespace {

// Little-endian stores, written out so the format never depends on the host's byte order.
inline void store_le16(char* p, uint16_t v) {
  if constexpr (std::endian::native == std::endian::little) {
    std::memcpy(p, &v, 2);
  } else {
    p[0] = static_cast<char>(v & 0xff);
    p[1] = static_cast<char>(v >> 8);
  }
}

inline void store_le32(char* p, uint32_t v) {
  if constexpr (std::endian::native == std::endian::little) {
    std::memcpy(p, &v, 4);
  } else {
    p[0] = static_cast<char>(v & 0xff);
    p[1] = static_cast<char>((v >> 8) & 0xff);
    p[2] = static_cast<char>((v >> 16) & 0xff);
    p[3] = static_cast<char>(v >> 24);
  }
}

enum class Dtype { kF32, kF16, kU16, kU8, kU32 };

const char* dtype_name(Dtype t) {
  switch (t) {
    case Dtype::kF32:
      return "f32";
    case Dtype::kF16:
      return "f16";
    case Dtype::kU16:
      return "u16";
    case Dtype::kU8:
      return "u8";
    case Dtype::kU32:
      return "u32";
  }
  return "?";
}

int dtype_size(Dtype t) {
  switch (t) {
    case Dtype::kF32:
    case Dtype::kU32:
      return 4;
    case Dtype::kF16:
    case Dtype::kU16:
      return 2;
    case Dtype::kU8:
      return 1;
  }
  return 1;
}

// One field's block in the payload, with where its values come from.
struct Block {
  v1::Field field = v1::FIELD_UNSPECIFIED;
  Dtype dtype = Dtype::kF32;
  int components = 1;
  int esize = 4;
  int64_t offset = 0;  // bytes in the payload
  int64_t length = 0;  // bytes
  const double* src_f = nullptr;
  const uint8_t* src_u8 = nullptr;
  const uint32_t* src_u32 = nullptr;
  // kU16: q = clamp(round((x - lo[a]) * scale[a]), 0, 65535) on axis a.
  double lo[3] = {0, 0, 0};
  double scale[3] = {0, 0, 0};
  // A surface block: its rows (-1 for a per-particle block) and its quantisation box.
  int64_t rows = -1;
  double quant_lo[3] = {0, 0, 0};
  double quant_hi[3] = {0, 0, 0};
};

// q = clamp(round((x - lo) * scale), 0, 65535); NaN gives 0.
inline uint16_t quantize_one(double x, double lo, double scale) {
  double t = (x - lo) * scale;
  t = t > 0.0 ? t : 0.0;
  t = t < 65535.0 ? t : 65535.0;
  return static_cast<uint16_t>(static_cast<int32_t>(t + 0.5));
}

// Quantises elements [e0, e1) of a Dim-component position array: a partial particle at each
// end, whole particles in between (axes unrolled, box in registers).
template <int Dim>
void quantize(const Block& b, int64_t e0, int64_t e1, char* out) {
  const double* src = b.src_f;
  int64_t i = e0;
  for (int a = static_cast<int>(e0 % Dim); a != 0 && i < e1; a = (a + 1) % Dim, ++i, out += 2) {
    store_le16(out, quantize_one(src[i], b.lo[a], b.scale[a]));
  }
  double lo[Dim], scale[Dim];
  for (int a = 0; a < Dim; ++a) {
    lo[a] = b.lo[a];
    scale[a] = b.scale[a];
  }
  for (; i + Dim <= e1; i += Dim, out += 2 * Dim) {
    for (int a = 0; a < Dim; ++a) {
      store_le16(out + 2 * a, quantize_one(src[i + a], lo[a], scale[a]));
    }
  }
  for (int a = 0; i < e1; ++a, ++i, out += 2) {
    store_le16(out, quantize_one(src[i], lo[a], scale[a]));
  }
}

// Writes elements [e0, e1) of the block's flat array (particle-major, then component) to out.
void encode_elements(const Block& b, int64_t e0, int64_t e1, char* out) {
  switch (b.dtype) {
    case Dtype::kF32: {
      const double* src = b.src_f;
      for (int64_t i = e0; i < e1; ++i, out += 4) {
        store_le32(out, std::bit_cast<uint32_t>(static_cast<float>(src[i])));
      }
      return;
    }
    case Dtype::kF16: {
      const double* src = b.src_f;
      for (int64_t i = e0; i < e1; ++i, out += 2) store_le16(out, double_to_half(src[i]));
      return;
    }
    case Dtype::kU16:
      if (b.components == 3) {
        quantize<3>(b, e0, e1, out);
      } else {
        quantize<2>(b, e0, e1, out);
      }
      return;
    case Dtype::kU8:
      std::memcpy(out, b.src_u8 + e0, static_cast<size_t>(e1 - e0));
      return;
    case Dtype::kU32: {
      const uint32_t* src = b.src_u32;
      for (int64_t i = e0; i < e1; ++i, out += 4) store_le32(out, src[i]);
      return;
    }
  }
}

// Writes bytes [begin, end) of the block (offsets relative to the block) to out. The range may
// start or end inside an element (chunk boundaries need not fall on element boundaries).
void encode_block_bytes(const Block& b, int64_t begin, int64_t end, char* out) {
  const int es = b.esize;
  int64_t e = begin / es;
  const int64_t r = begin % es;
  char tmp[8];
  if (r != 0) {
    encode_elements(b, e, e + 1, tmp);
    const int64_t n = std::min<int64_t>(es - r, end - begin);
    std::memcpy(out, tmp + r, static_cast<size_t>(n));
    out += n;
    begin += n;
    ++e;
    if (begin == end) return;
  }
  const int64_t full_end = end / es;  // >= e, since begin == e * es here
  if (full_end > e) {
    encode_elements(b, e, full_end, out);
    out += (full_end - e) * es;
  }
  const int64_t tail = end - full_end * es;
  if (tail > 0) {
    encode_elements(b, full_end, full_end + 1, tmp);
    std::memcpy(out, tmp, static_cast<size_t>(tail));
  }
}

// Checks that a requested field is present with the expected number of values.
template <typename T>
const T* field_source(const std::vector<T>& values, int64_t expected, v1::Field field,
                      const char* member) {
  SPH_CHECK(static_cast<int64_t>(values.size()) == expected,
            "encode_frame: ", v1::Field_Name(field), " requested but FrameData.", member, " has ",
            values.size(), " values, expected ", expected,
            values.empty() ? " (the snapshot did not take it)" : "");
  return values.data();
}

}  // namespace

uint16_t double_to_half(double d) {
  // Branch-light: the two branches below are predictable for real data, and the rounding is
  // done by integer addition rather than by comparisons.
  const uint64_t bits = std::bit_cast<uint64_t>(d);
  const uint16_t sign = static_cast<uint16_t>((bits >> 48) & 0x8000u);
  const uint64_t abs = bits & ~(uint64_t{1} << 63);
  if (abs >= 0x3f10000000000000u) {    // |d| >= 2^-14, the smallest normal half (or inf/NaN)
    if (abs >= 0x40effe0000000000u) {  // |d| >= 65520 rounds to inf (65520 ties to even)
      if (abs > 0x7ff0000000000000u) {
        // NaN: quiet, keeping the top payload bits.
        return static_cast<uint16_t>(sign | 0x7e00u | ((abs >> 42) & 0x3ffu));
      }
      return sign | 0x7c00u;
    }
    // Rebias the exponent (1023 -> 15) and keep 10 of the 52 mantissa bits, rounding to nearest
    // even: add just under half an ulp plus the kept lsb. A carry bumps the exponent.
    uint64_t v = abs - (uint64_t{1023 - 15} << 52);
    v += ((uint64_t{1} << 41) - 1) + ((v >> 42) & 1);
    return static_cast<uint16_t>(sign | (v >> 42));
  }
  // Subnormal half or zero: |d| in units of 2^-24 (up to 0x400, the smallest normal, when it
  // rounds up). Adding 2^28, whose double ulp is 2^-24, rounds exactly that way (nearest even,
  // the default FP environment), leaving the count in the low mantissa bits.
  const double t = std::bit_cast<double>(abs) + 0x1p28;
  return static_cast<uint16_t>(sign |
                               (std::bit_cast<uint64_t>(t) - std::bit_cast<uint64_t>(0x1p28)));
}

uint16_t float_to_half(float f) { return double_to_half(static_cast<double>(f)); }

float half_to_float(uint16_t h) {
  const uint32_t sign = static_cast<uint32_t>(h & 0x8000u) << 16;
  const uint32_t exp = (h >> 10) & 0x1fu;
  const uint32_t mant = h & 0x3ffu;
  if (exp == 0) {
    // Zero or subnormal: mant * 2^-24, exact in float.
    const float v = static_cast<float>(mant) * 0x1p-24f;
    return sign ? -v : v;
  }
  if (exp == 31) return std::bit_cast<float>(sign | 0x7f800000u | (mant << 13));
  return std::bit_cast<float>(sign | ((exp + 112) << 23) | (mant << 13));
}

absl::Status validate_frame_options(const v1::FrameRequestOptions& options,
                                    const std::string& prefix) {
  std::string p = prefix;
  if (!p.empty() && p.back() != '.') p += '.';
  bool seen[v1::Field_ARRAYSIZE] = {};
  const auto& fields = options.fields();  // raw ints: proto3 keeps unknown enum values
  for (int i = 0; i < fields.size(); ++i) {
    const int f = fields.Get(i);
    const std::string path = absl::StrCat(p, "fields[", i, "]: ");
    if (f == v1::FIELD_UNSPECIFIED) {
      return absl::InvalidArgumentError(absl::StrCat(path, "FIELD_UNSPECIFIED is not a field"));
    }
    if (!v1::Field_IsValid(f)) {
      return absl::InvalidArgumentError(absl::StrCat(path, "unknown field ", f));
    }
    if (f == v1::FIELD_SURFACE_VERTEX || f == v1::FIELD_SURFACE_FACE) {
      return absl::InvalidArgumentError(
          absl::StrCat(path, v1::Field_Name(static_cast<v1::Field>(f)),
                       " is not a particle field; ask for a surface with ", p, "surface"));
    }
    if (seen[f]) {
      return absl::InvalidArgumentError(
          absl::StrCat(path, v1::Field_Name(static_cast<v1::Field>(f)), " given twice"));
    }
    seen[f] = true;
  }
  if (!v1::Encoding_IsValid(options.encoding())) {
    return absl::InvalidArgumentError(
        absl::StrCat(p, "encoding: unknown value ", static_cast<int>(options.encoding())));
  }
  if (!v1::ParticleSet_IsValid(options.particles())) {
    return absl::InvalidArgumentError(
        absl::StrCat(p, "particles: unknown value ", static_cast<int>(options.particles())));
  }
  if (options.has_surface()) {
    if (options.surface().omit_particles() && options.fields_size() > 0) {
      return absl::InvalidArgumentError(
          absl::StrCat(p, "surface.omit_particles: a frame without particles takes no fields, got ",
                       options.fields_size()));
    }
    return validate_surface_request(options.surface(), absl::StrCat(p, "surface."));
  }
  return absl::OkStatus();
}

std::vector<v1::Field> effective_fields(const v1::FrameRequestOptions& options) {
  if (options.has_surface() && options.surface().omit_particles()) return {};
  std::vector<v1::Field> out;
  out.reserve(std::max(1, options.fields_size()));
  for (int i = 0; i < options.fields_size(); ++i) out.push_back(options.fields(i));
  if (out.empty()) out.push_back(v1::FIELD_POSITION);
  return out;
}

bool encode_frame(const FrameData& data, const v1::FrameRequestOptions& options,
                  int64_t frame_index, int64_t frames_missed, int64_t chunk_bytes,
                  const std::function<bool(v1::FrameChunk&&)>& sink, const FrameSurface* surface) {
  SPH_CHECK(chunk_bytes >= 1024, "encode_frame: chunk_bytes ", chunk_bytes, " < 1024");
  SPH_CHECK(data.dimension == 2 || data.dimension == 3, "encode_frame: dimension ", data.dimension);
  SPH_CHECK(data.num_particles >= 0, "encode_frame: num_particles ", data.num_particles);
  const int dim = data.dimension;
  const int64_t n = data.num_particles;
  const v1::Encoding encoding = options.encoding();
  const bool half = encoding == v1::ENCODING_FLOAT16;
  const bool quantized = encoding == v1::ENCODING_QUANTIZED16;
  SPH_CHECK(v1::Encoding_IsValid(encoding), "encode_frame: unvalidated encoding ",
            static_cast<int>(encoding));

  // Plan the blocks.
  const std::vector<v1::Field> fields = effective_fields(options);
  std::vector<Block> blocks;
  blocks.reserve(fields.size());
  int64_t payload = 0;
  for (const v1::Field field : fields) {
    Block b;
    b.field = field;
    switch (field) {
      case v1::FIELD_POSITION:
        b.components = dim;
        b.src_f = field_source(data.position, n * dim, field, "position");
        b.dtype = quantized ? Dtype::kU16 : half ? Dtype::kF16 : Dtype::kF32;
        if (quantized) {
          for (int a = 0; a < dim; ++a) {
            const double lo = data.domain_lo[a], hi = data.domain_hi[a];
            b.lo[a] = lo;
            b.scale[a] = hi > lo ? 65535.0 / (hi - lo) : 0.0;  // a flat axis encodes as 0
          }
        }
        break;
      case v1::FIELD_VELOCITY:
        b.components = dim;
        b.src_f = field_source(data.velocity, n * dim, field, "velocity");
        b.dtype = half ? Dtype::kF16 : Dtype::kF32;
        break;
      case v1::FIELD_DENSITY:
        b.src_f = field_source(data.density, n, field, "density");
        b.dtype = half ? Dtype::kF16 : Dtype::kF32;
        break;
      case v1::FIELD_PRESSURE:
        b.src_f = field_source(data.pressure, n, field, "pressure");
        b.dtype = half ? Dtype::kF16 : Dtype::kF32;
        break;
      case v1::FIELD_KIND:
        b.src_u8 = field_source(data.kind, n, field, "kind");
        b.dtype = Dtype::kU8;
        break;
      case v1::FIELD_ID:
        b.src_u32 = field_source(data.id, n, field, "id");
        b.dtype = Dtype::kU32;
        break;
      default:
        SPH_CHECK(false, "encode_frame: unvalidated field ", static_cast<int>(field));
    }
    b.esize = dtype_size(b.dtype);
    b.offset = payload;
    b.length = n * b.components * b.esize;
    payload += b.length;
    blocks.push_back(b);
  }
  SPH_CHECK(options.has_surface() == (surface != nullptr), "encode_frame: a surface ",
            options.has_surface() ? "requested but not given" : "given but not requested");
  if (surface) {
    const surface::SurfaceMesh& mesh = surface->mesh;
    SPH_CHECK(mesh.dimension == dim, "encode_frame: a ", mesh.dimension, "D surface for a ", dim,
              "D frame");
    Block vb;
    vb.field = v1::FIELD_SURFACE_VERTEX;
    vb.components = dim;
    vb.rows = mesh.num_vertices();
    vb.src_f = mesh.vertices.data();
    vb.dtype = quantized ? Dtype::kU16 : half ? Dtype::kF16 : Dtype::kF32;
    if (quantized) {
      // Over the vertices' own box (a surface reaches past the particles, and past the domain
      // where the fluid touches a wall).
      for (int a = 0; a < dim; ++a) {
        double lo = INFINITY, hi = -INFINITY;
        for (int64_t i = 0; i < vb.rows; ++i) {
          const double x = mesh.vertices[i * dim + a];
          if (!std::isfinite(x)) continue;  // (never in a reconstructed surface)
          lo = std::min(lo, x);
          hi = std::max(hi, x);
        }
        if (!(hi >= lo) || !std::isfinite(hi - lo)) lo = hi = 0;
        vb.quant_lo[a] = lo;
        vb.quant_hi[a] = hi;
        vb.lo[a] = lo;
        vb.scale[a] = hi > lo ? 65535.0 / (hi - lo) : 0.0;
      }
    }
    Block fb;
    fb.field = v1::FIELD_SURFACE_FACE;
    fb.components = dim;
    fb.rows = mesh.num_faces();
    fb.src_u32 = mesh.faces.data();
    fb.dtype = Dtype::kU32;
    for (Block* b : {&vb, &fb}) {
      b->esize = dtype_size(b->dtype);
      b->offset = payload;
      b->length = b->rows * b->components * b->esize;
      payload += b->length;
      blocks.push_back(*b);
    }
  }

  const int64_t num_chunks = std::max<int64_t>(1, (payload + chunk_bytes - 1) / chunk_bytes);
  SPH_CHECK(num_chunks <= std::numeric_limits<int32_t>::max(), "encode_frame: ", num_chunks,
            " chunks");

  for (int64_t k = 0; k < num_chunks; ++k) {
    v1::FrameChunk chunk;
    chunk.set_frame_index(frame_index);
    chunk.set_chunk_index(static_cast<int32_t>(k));
    if (k == 0) {
      v1::FrameHeader* h = chunk.mutable_header();
      h->set_frame_index(frame_index);
      h->set_step(data.step);
      h->set_time(data.time);
      h->set_num_particles(n);
      h->set_dimension(dim);
      for (const Block& b : blocks) {
        v1::FieldBlock* fb = h->add_blocks();
        fb->set_field(b.field);
        fb->set_dtype(dtype_name(b.dtype));
        fb->set_components(b.components);
        fb->set_offset(b.offset);
        fb->set_length(b.length);
        if (b.rows >= 0) fb->set_rows(b.rows);
        if (b.dtype == Dtype::kU16) {
          for (int a = 0; a < dim; ++a) {
            fb->add_quantization_lo(b.rows >= 0 ? b.quant_lo[a] : data.domain_lo[a]);
            fb->add_quantization_hi(b.rows >= 0 ? b.quant_hi[a] : data.domain_hi[a]);
          }
        }
      }
      for (const v1::BodyPose& b : data.bodies) *h->add_bodies() = b;
      if (surface) {
        v1::SurfaceInfo* si = h->mutable_surface();
        si->set_num_vertices(surface->mesh.num_vertices());
        si->set_num_faces(surface->mesh.num_faces());
        si->set_voxel_size(surface->mesh.voxel_size);
        si->set_radius(surface->mesh.radius);
        si->set_wall_seconds(surface->wall_seconds);
      }
      h->set_payload_bytes(payload);
      h->set_num_chunks(static_cast<int32_t>(num_chunks));
      *h->mutable_diagnostics() = data.diagnostics;
      h->set_frames_missed(frames_missed);
      if (!data.probes.names().empty()) *h->mutable_probes() = data.probes;
    }
    const int64_t begin = k * chunk_bytes;
    const int64_t end = std::min(payload, begin + chunk_bytes);
    if (end > begin) {
      std::string* out = chunk.mutable_data();
      out->resize(static_cast<size_t>(end - begin));
      char* dst = out->data();
      for (const Block& b : blocks) {
        const int64_t lo = std::max(begin, b.offset);
        const int64_t hi = std::min(end, b.offset + b.length);
        if (lo >= hi) continue;
        encode_block_bytes(b, lo - b.offset, hi - b.offset, dst + (lo - begin));
      }
    }
    if (!sink(std::move(chunk))) return false;
  }
  return true;
}

}  // namespace sph::service
