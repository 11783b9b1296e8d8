#include "client/frame_decoder.h"

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstring>
#include <limits>
#include <utility>

#include "absl/strings/escaping.h"
#include "absl/strings/str_cat.h"

namespace sph::client {

namespace {

// Little-endian loads, spelled out so decoding does not depend on the host's byte order.
inline uint16_t load_le16(const char* p) {
  if constexpr (std::endian::native == std::endian::little) {
    uint16_t v;
    std::memcpy(&v, p, 2);
    return v;
  } else {
    const auto* u = reinterpret_cast<const unsigned char*>(p);
    return static_cast<uint16_t>(u[0] | (u[1] << 8));
  }
}

inline uint32_t load_le32(const char* p) {
  if constexpr (std::endian::native == std::endian::little) {
    uint32_t v;
    std::memcpy(&v, p, 4);
    return v;
  } else {
    const auto* u = reinterpret_cast<const unsigned char*>(p);
    return static_cast<uint32_t>(u[0]) | (static_cast<uint32_t>(u[1]) << 8) |
           (static_cast<uint32_t>(u[2]) << 16) | (static_cast<uint32_t>(u[3]) << 24);
  }
}

// binary16 -> binary32, exact (the decoder's own copy; no server code here).
inline float half_to_float(uint16_t h) {
  const uint32_t sign = static_cast<uint32_t>(h & 0x8000u) << 16;
  const uint32_t exp = (h >> 10) & 0x1fu;
  const uint32_t mant = h & 0x3ffu;
  if (exp == 0) {
    const float v = static_cast<float>(mant) * 0x1p-24f;
    return sign ? -v : v;
  }
  if (exp == 31) return std::bit_cast<float>(sign | 0x7f800000u | (mant << 13));
  return std::bit_cast<float>(sign | ((exp + 112) << 23) | (mant << 13));
}

enum class Dtype { kF32, kF16, kU16, kU8, kU32 };

bool parse_dtype(const std::string& s, Dtype* t, int* size) {
  if (s == "f32") {
    *t = Dtype::kF32, *size = 4;
  } else if (s == "f16") {
    *t = Dtype::kF16, *size = 2;
  } else if (s == "u16") {
    *t = Dtype::kU16, *size = 2;
  } else if (s == "u8") {
    *t = Dtype::kU8, *size = 1;
  } else if (s == "u32") {
    *t = Dtype::kU32, *size = 4;
  } else {
    return false;
  }
  return true;
}

// The dtypes a known field may have, and its components; false for fields this client does not
// know (their blocks are checked for layout and skipped).
bool field_layout(int field, int dimension, Dtype dtype, bool* dtype_ok, int* components) {
  switch (field) {
    case v1::FIELD_POSITION:
      *dtype_ok = dtype == Dtype::kF32 || dtype == Dtype::kF16 || dtype == Dtype::kU16;
      *components = dimension;
      return true;
    case v1::FIELD_VELOCITY:
      *dtype_ok = dtype == Dtype::kF32 || dtype == Dtype::kF16;
      *components = dimension;
      return true;
    case v1::FIELD_DENSITY:
    case v1::FIELD_PRESSURE:
      *dtype_ok = dtype == Dtype::kF32 || dtype == Dtype::kF16;
      *components = 1;
      return true;
    case v1::FIELD_KIND:
      *dtype_ok = dtype == Dtype::kU8;
      *components = 1;
      return true;
    case v1::FIELD_ID:
      *dtype_ok = dtype == Dtype::kU32;
      *components = 1;
      return true;
    case v1::FIELD_SURFACE_VERTEX:
      *dtype_ok = dtype == Dtype::kF32 || dtype == Dtype::kF16 || dtype == Dtype::kU16;
      *components = dimension;
      return true;
    case v1::FIELD_SURFACE_FACE:
      *dtype_ok = dtype == Dtype::kU32;
      *components = dimension;
      return true;
    default:
      return false;
  }
}

std::string field_name(int field) {
  if (v1::Field_IsValid(field)) return v1::Field_Name(static_cast<v1::Field>(field));
  return absl::StrCat("field ", field);
}

// Decodes `count` floating-point values of a block into out.
void decode_floats(const v1::FieldBlock& b, Dtype dtype, int64_t count, const char* p,
                   std::vector<float>* out) {
  out->resize(static_cast<size_t>(count));
  float* dst = out->data();
  switch (dtype) {
    case Dtype::kF32:
      for (int64_t i = 0; i < count; ++i) dst[i] = std::bit_cast<float>(load_le32(p + 4 * i));
      return;
    case Dtype::kF16:
      for (int64_t i = 0; i < count; ++i) dst[i] = half_to_float(load_le16(p + 2 * i));
      return;
    case Dtype::kU16: {
      // x = (1 - t) lo + t hi, t = q / 65535: exactly lo and hi at the ends, and finite for any
      // finite lo and hi (lo + q (hi - lo) / 65535 overflowed to inf once hi - lo came near
      // double's range; found by fuzzing).
      const int comps = b.components();
      double lo[3], hi[3];
      for (int a = 0; a < comps; ++a) {
        lo[a] = b.quantization_lo(a);
        hi[a] = b.quantization_hi(a);
      }
      int axis = 0;
      for (int64_t i = 0; i < count; ++i) {
        const double t = load_le16(p + 2 * i) / 65535.0;
        dst[i] = static_cast<float>((1 - t) * lo[axis] + t * hi[axis]);
        if (++axis == comps) axis = 0;
      }
      return;
    }
    default:
      return;  // not a float dtype; excluded by validate_frame_header
  }
}

}  // namespace

absl::Status validate_frame_header(const v1::FrameHeader& h) {
  const int dim = h.dimension();
  if (dim != 2 && dim != 3) {
    return absl::InvalidArgumentError(absl::StrCat("header.dimension: ", dim, " is not 2 or 3"));
  }
  const int64_t n = h.num_particles();
  if (n < 0) return absl::InvalidArgumentError(absl::StrCat("header.num_particles: ", n, " < 0"));
  const int64_t payload = h.payload_bytes();
  if (payload < 0) {
    return absl::InvalidArgumentError(absl::StrCat("header.payload_bytes: ", payload, " < 0"));
  }
  if (h.num_chunks() < 1) {
    return absl::InvalidArgumentError(absl::StrCat("header.num_chunks: ", h.num_chunks(), " < 1"));
  }
  std::vector<std::pair<int64_t, int64_t>> spans;  // (offset, length)
  spans.reserve(static_cast<size_t>(h.blocks_size()));
  std::vector<int> seen;
  int64_t total = 0;
  for (int i = 0; i < h.blocks_size(); ++i) {
    const v1::FieldBlock& b = h.blocks(i);
    const std::string path = absl::StrCat("header.blocks[", i, "].");
    const int field = static_cast<int>(b.field());
    if (field == v1::FIELD_UNSPECIFIED) {
      return absl::InvalidArgumentError(absl::StrCat(path, "field: FIELD_UNSPECIFIED"));
    }
    if (std::find(seen.begin(), seen.end(), field) != seen.end()) {
      return absl::InvalidArgumentError(
          absl::StrCat(path, "field: ", field_name(field), " given twice"));
    }
    seen.push_back(field);
    Dtype dtype;
    int esize;
    if (!parse_dtype(b.dtype(), &dtype, &esize)) {
      return absl::InvalidArgumentError(
          absl::StrCat(path, "dtype: unknown dtype \"", absl::CHexEscape(b.dtype()), "\""));
    }
    bool dtype_ok = true;
    int components = b.components();
    if (field_layout(field, dim, dtype, &dtype_ok, &components)) {
      if (!dtype_ok) {
        return absl::InvalidArgumentError(
            absl::StrCat(path, "dtype: \"", b.dtype(), "\" is not a dtype of ", field_name(field)));
      }
      if (b.components() != components) {
        return absl::InvalidArgumentError(absl::StrCat(path, "components: ", b.components(),
                                                       " for ", field_name(field), ", expected ",
                                                       components));
      }
    } else if (components < 1) {
      return absl::InvalidArgumentError(absl::StrCat(path, "components: ", components, " < 1"));
    }
    const int64_t offset = b.offset(), length = b.length();
    if (offset < 0 || length < 0 || offset > payload || length > payload - offset) {
      return absl::InvalidArgumentError(absl::StrCat(path, "offset ", offset, ", length ", length,
                                                     ": outside the payload of ", payload,
                                                     " bytes"));
    }
    // length must be rows * components * esize; compare without overflowing. A surface block
    // has its own row count, every other block one row per particle.
    const bool surface_block = field == v1::FIELD_SURFACE_VERTEX || field == v1::FIELD_SURFACE_FACE;
    const int64_t rows = surface_block ? b.rows() : n;
    if (rows < 0) return absl::InvalidArgumentError(absl::StrCat(path, "rows: ", rows, " < 0"));
    if (surface_block && h.has_surface()) {
      const int64_t want =
          field == v1::FIELD_SURFACE_VERTEX ? h.surface().num_vertices() : h.surface().num_faces();
      if (rows != want) {
        return absl::InvalidArgumentError(
            absl::StrCat(path, "rows: ", rows, ", but header.surface says ", want,
                         field == v1::FIELD_SURFACE_VERTEX ? " vertices" : " faces"));
      }
    }
    const int64_t per_row = static_cast<int64_t>(components) * esize;
    if (rows > std::numeric_limits<int64_t>::max() / per_row || rows * per_row != length) {
      return absl::InvalidArgumentError(absl::StrCat(path, "length: ", length, " bytes, but ", rows,
                                                     surface_block ? " rows x " : " particles x ",
                                                     components, " components x ", esize,
                                                     " bytes (", b.dtype(), ") disagree"));
    }
    if (dtype == Dtype::kU16) {
      if (b.quantization_lo_size() != components || b.quantization_hi_size() != components) {
        return absl::InvalidArgumentError(absl::StrCat(
            path, "quantization_lo/hi: ", b.quantization_lo_size(), "/", b.quantization_hi_size(),
            " values, expected ", components, " for dtype u16"));
      }
      for (int a = 0; a < components; ++a) {
        if (!std::isfinite(b.quantization_lo(a)) || !std::isfinite(b.quantization_hi(a))) {
          return absl::InvalidArgumentError(
              absl::StrCat(path, "quantization_lo/hi[", a, "]: not finite"));
        }
      }
    }
    if (length > payload - total) {
      return absl::InvalidArgumentError(
          absl::StrCat("header.payload_bytes: ", payload, ", less than the blocks' lengths"));
    }
    total += length;
    spans.emplace_back(offset, length);
  }
  if (total != payload) {
    return absl::InvalidArgumentError(absl::StrCat("header.payload_bytes: ", payload,
                                                   ", but the blocks' lengths sum to ", total));
  }
  const bool has_vertices =
      std::find(seen.begin(), seen.end(), v1::FIELD_SURFACE_VERTEX) != seen.end();
  const bool has_faces = std::find(seen.begin(), seen.end(), v1::FIELD_SURFACE_FACE) != seen.end();
  if (h.has_surface() != has_vertices || h.has_surface() != has_faces) {
    return absl::InvalidArgumentError(
        h.has_surface() ? "header.surface: set, but a FIELD_SURFACE_VERTEX or FIELD_SURFACE_FACE "
                          "block is missing"
                        : "header.blocks: surface blocks without header.surface");
  }
  std::sort(spans.begin(), spans.end());
  for (size_t i = 1; i < spans.size(); ++i) {
    if (spans[i].first < spans[i - 1].first + spans[i - 1].second) {
      return absl::InvalidArgumentError(absl::StrCat("header.blocks: the block at offset ",
                                                     spans[i].first, " overlaps the one at ",
                                                     spans[i - 1].first));
    }
  }
  return absl::OkStatus();
}

absl::StatusOr<DecodedFrame> decode_frame(const v1::FrameHeader& header,
                                          const std::string& payload) {
  if (absl::Status s = validate_frame_header(header); !s.ok()) return s;
  if (static_cast<int64_t>(payload.size()) != header.payload_bytes()) {
    return absl::InvalidArgumentError(absl::StrCat(
        "payload: ", payload.size(), " bytes, header.payload_bytes ", header.payload_bytes()));
  }
  DecodedFrame f;
  f.dimension = header.dimension();
  f.num_particles = header.num_particles();
  for (const v1::FieldBlock& b : header.blocks()) {
    Dtype dtype;
    int esize;
    parse_dtype(b.dtype(), &dtype, &esize);  // validated above
    const char* p = payload.data() + b.offset();
    const int64_t count = b.length() / esize;  // = num_particles * components
    switch (b.field()) {
      case v1::FIELD_POSITION:
        decode_floats(b, dtype, count, p, &f.position);
        break;
      case v1::FIELD_VELOCITY:
        decode_floats(b, dtype, count, p, &f.velocity);
        break;
      case v1::FIELD_DENSITY:
        decode_floats(b, dtype, count, p, &f.density);
        break;
      case v1::FIELD_PRESSURE:
        decode_floats(b, dtype, count, p, &f.pressure);
        break;
      case v1::FIELD_KIND:
        f.kind.assign(reinterpret_cast<const uint8_t*>(p),
                      reinterpret_cast<const uint8_t*>(p) + count);
        break;
      case v1::FIELD_ID:
        f.id.resize(static_cast<size_t>(count));
        for (int64_t i = 0; i < count; ++i) f.id[i] = load_le32(p + 4 * i);
        break;
      case v1::FIELD_SURFACE_VERTEX:
        decode_floats(b, dtype, count, p, &f.surface_vertices);
        break;
      case v1::FIELD_SURFACE_FACE:
        f.surface_faces.resize(static_cast<size_t>(count));
        for (int64_t i = 0; i < count; ++i) f.surface_faces[i] = load_le32(p + 4 * i);
        break;
      default:
        break;  // a field this client does not know
    }
  }
  if (header.has_surface()) {
    f.has_surface = true;
    const uint64_t nv = static_cast<uint64_t>(header.surface().num_vertices());
    for (size_t i = 0; i < f.surface_faces.size(); ++i) {
      if (f.surface_faces[i] >= nv) {
        return absl::InvalidArgumentError(absl::StrCat(
            "surface: face ", i / static_cast<size_t>(f.dimension), " has vertex index ",
            f.surface_faces[i], ", not below the ", nv, " vertices"));
      }
    }
  }
  f.header = header;
  return f;
}

void FrameAssembler::reset() {
  in_progress_ = false;
  header_.Clear();
  next_chunk_ = 0;
  payload_.clear();  // keeps its capacity for the next frame
}

absl::Status FrameAssembler::start(const v1::FrameChunk& chunk) {
  if (!chunk.has_header()) {
    return absl::InvalidArgumentError(
        absl::StrCat("chunk 0 of frame ", chunk.frame_index(), " has no header"));
  }
  const v1::FrameHeader& h = chunk.header();
  if (h.frame_index() != chunk.frame_index()) {
    return absl::InvalidArgumentError(absl::StrCat("chunk 0 of frame ", chunk.frame_index(),
                                                   ": header.frame_index is ", h.frame_index()));
  }
  if (absl::Status s = validate_frame_header(h); !s.ok()) {
    return absl::InvalidArgumentError(
        absl::StrCat("frame ", chunk.frame_index(), ": ", s.message()));
  }
  header_ = h;
  frame_index_ = chunk.frame_index();
  next_chunk_ = 0;
  payload_.clear();  // capacity grows with the data received (add()), never on the header's word
  in_progress_ = true;
  return absl::OkStatus();
}

absl::StatusOr<std::optional<DecodedFrame>> FrameAssembler::add(const v1::FrameChunk& chunk) {
  const int64_t fi = chunk.frame_index();
  const int32_t ci = chunk.chunk_index();
  if (!in_progress_) {
    if (ci != 0) {
      if (have_last_ && fi == last_frame_index_ && ci >= last_num_chunks_) {
        return absl::DataLossError(absl::StrCat("chunk ", ci, " of frame ", fi,
                                                ": num_chunks exceeded (the frame had ",
                                                last_num_chunks_, ")"));
      }
      return absl::DataLossError(
          absl::StrCat("chunk ", ci, " of frame ", fi, " without its chunk 0"));
    }
    if (absl::Status s = start(chunk); !s.ok()) {
      reset();
      return s;
    }
  } else {
    if (fi != frame_index_) {
      const std::string msg =
          absl::StrCat("chunk ", ci, " of frame ", fi, " while frame ", frame_index_,
                       " is incomplete (", next_chunk_, " of ", header_.num_chunks(), " chunks)");
      reset();
      return absl::DataLossError(msg);
    }
    if (ci != next_chunk_) {
      const std::string msg = ci >= header_.num_chunks()
                                  ? absl::StrCat("chunk ", ci, " of frame ", fi, ": num_chunks ",
                                                 header_.num_chunks(), " exceeded")
                                  : absl::StrCat("chunk ", ci, " of frame ", fi,
                                                 " out of order: expected chunk ", next_chunk_);
      reset();
      return absl::DataLossError(msg);
    }
    if (chunk.has_header()) {
      reset();
      return absl::InvalidArgumentError(
          absl::StrCat("chunk ", ci, " of frame ", fi, " has a header (only chunk 0 may)"));
    }
  }

  const std::string& data = chunk.data();
  const int64_t want = header_.payload_bytes();
  if (static_cast<int64_t>(data.size()) > want - static_cast<int64_t>(payload_.size())) {
    const std::string msg =
        absl::StrCat("chunk ", ci, " of frame ", fi, ": ", payload_.size() + data.size(),
                     " bytes received, more than payload_bytes ", want);
    reset();
    return absl::DataLossError(msg);
  }
  const size_t needed = payload_.size() + data.size();
  if (needed > payload_.capacity()) {
    // Grow geometrically with the data that arrives, capped at payload_bytes: memory follows
    // what was received (at most twice it), never the header's claim.
    payload_.reserve(static_cast<size_t>(
        std::min<int64_t>(want, std::max<int64_t>(needed, 2 * payload_.capacity()))));
  }
  payload_.append(data);
  ++next_chunk_;
  if (next_chunk_ < header_.num_chunks()) return std::optional<DecodedFrame>();

  // Last chunk.
  absl::StatusOr<std::optional<DecodedFrame>> result;
  if (static_cast<int64_t>(payload_.size()) != want) {
    result = absl::DataLossError(absl::StrCat("frame ", fi, " ended after ", payload_.size(),
                                              " of its ", want, " payload bytes"));
  } else if (absl::StatusOr<DecodedFrame> frame = decode_frame(header_, payload_); !frame.ok()) {
    result = frame.status();
  } else {
    result = std::optional<DecodedFrame>(std::move(*frame));
    have_last_ = true;
    last_frame_index_ = fi;
    last_num_chunks_ = header_.num_chunks();
  }
  reset();
  return result;
}

}  // namespace sph::client
