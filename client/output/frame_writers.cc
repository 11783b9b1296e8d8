#include "client/output/frame_writers.h"

#include <algorithm>
#include <bit>
#include <charconv>
#include <cstring>
#include <limits>
#include <string>
#include <utility>
#include <vector>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "client/output/file_sink.h"

namespace sph::client {

namespace {

using output_internal::FileSink;
using output_internal::store_le;

#define SPH_RETURN_IF_ERROR(expr)    \
  do {                               \
    const absl::Status _st = (expr); \
    if (!_st.ok()) return _st;       \
  } while (0)

// Shortest text that reads back as the same double ("0.1", "1e-05", "3").
std::string shortest(double v) {
  char buf[32];
  const auto r = std::to_chars(buf, buf + sizeof(buf), v);
  return std::string(buf, r.ptr);
}

std::string xml_escape(const std::string& s) {
  std::string out;
  out.reserve(s.size());
  for (char c : s) {
    switch (c) {
      case '&':
        out += "&amp;";
        break;
      case '<':
        out += "&lt;";
        break;
      case '>':
        out += "&gt;";
        break;
      case '"':
        out += "&quot;";
        break;
      default:
        out += c;
    }
  }
  return out;
}

constexpr int64_t pad8(int64_t bytes) { return (bytes + 7) & ~int64_t{7}; }

// Writes n vectors of `dim` floats as n vectors of 3 (z = 0 when dim == 2), little-endian.
void write_vec3(FileSink& sink, const std::vector<float>& v, int64_t n, int dim) {
  if (dim == 3) {
    sink.write_le(v.data(), static_cast<size_t>(3 * n));
    return;
  }
  constexpr int64_t kPer = FileSink::kBufferBytes / 12;
  for (int64_t i0 = 0; i0 < n; i0 += kPer) {
    const int64_t m = std::min(kPer, n - i0);
    char* p = sink.reserve(static_cast<size_t>(m * 12));
    const float* src = v.data() + 2 * i0;
    for (int64_t i = 0; i < m; ++i, p += 12, src += 2) {
      store_le(p, src[0]);
      store_le(p + 4, src[1]);
      store_le(p + 8, 0.0f);
    }
    sink.commit(static_cast<size_t>(m * 12));
  }
}

// Writes the int64 sequence first, first + 1, ..., first + n - 1.
void write_iota64(FileSink& sink, int64_t first, int64_t n) {
  constexpr int64_t kPer = FileSink::kBufferBytes / 8;
  for (int64_t i0 = 0; i0 < n; i0 += kPer) {
    const int64_t m = std::min(kPer, n - i0);
    char* p = sink.reserve(static_cast<size_t>(m * 8));
    for (int64_t i = 0; i < m; ++i) store_le(p + 8 * i, first + i0 + i);
    sink.commit(static_cast<size_t>(m * 8));
  }
}

absl::Status require_positions(const DecodedFrame& f, const char* format) {
  if (f.num_particles > 0 && f.position.empty()) {
    return absl::InvalidArgumentError(
        absl::StrCat(format, " output needs positions; the frame has none"));
  }
  return absl::OkStatus();
}

// One array of the appended section.
struct VtpArray {
  std::string xml_attributes;  // type, Name, NumberOfComponents
  int64_t bytes;
};

}  // namespace

absl::Status check_decoded_frame(const DecodedFrame& f) {
  if (f.dimension != 2 && f.dimension != 3) {
    return absl::InvalidArgumentError(
        absl::StrCat("frame: dimension ", f.dimension, " is not 2 or 3"));
  }
  if (f.num_particles < 0) {
    return absl::InvalidArgumentError(
        absl::StrCat("frame: num_particles ", f.num_particles, " is negative"));
  }
  const auto fits = [&](const char* name, size_t size, int components) -> absl::Status {
    const uint64_t want = static_cast<uint64_t>(f.num_particles) * components;
    if (size != 0 && size != want) {
      return absl::InvalidArgumentError(absl::StrCat("frame: ", name, " has ", size,
                                                     " values, expected ", want, " (",
                                                     f.num_particles, " x ", components, ")"));
    }
    return absl::OkStatus();
  };
  SPH_RETURN_IF_ERROR(fits("position", f.position.size(), f.dimension));
  SPH_RETURN_IF_ERROR(fits("velocity", f.velocity.size(), f.dimension));
  SPH_RETURN_IF_ERROR(fits("density", f.density.size(), 1));
  SPH_RETURN_IF_ERROR(fits("pressure", f.pressure.size(), 1));
  SPH_RETURN_IF_ERROR(fits("kind", f.kind.size(), 1));
  SPH_RETURN_IF_ERROR(fits("id", f.id.size(), 1));
  return absl::OkStatus();
}

// ---------------------------------------------------------------------------------------------
// VTP

absl::Status write_vtp(const DecodedFrame& f, const std::string& path) {
  SPH_RETURN_IF_ERROR(check_decoded_frame(f));
  SPH_RETURN_IF_ERROR(require_positions(f, "vtp"));
  const int64_t n = f.num_particles;
  const bool has_vel = !f.velocity.empty(), has_rho = !f.density.empty(),
             has_p = !f.pressure.empty(), has_kind = !f.kind.empty(), has_id = !f.id.empty();

  // Appended blocks in document order (PointData, Points, Verts); each is a UInt64 byte count
  // and the bytes.
  int64_t offset = 0;
  const auto array_xml = [&](const std::string& indent, const std::string& attributes,
                             int64_t bytes) {
    std::string s = absl::StrCat(indent, "<DataArray ", attributes,
                                 " format=\"appended\" offset=\"", offset, "\"/>\n");
    offset += 8 + bytes;
    return s;
  };
  const std::string in4 = "        ";
  std::string point_data_xml;
  if (has_vel) {
    point_data_xml +=
        array_xml(in4, "type=\"Float32\" Name=\"velocity\" NumberOfComponents=\"3\"", 12 * n);
  }
  if (has_rho) point_data_xml += array_xml(in4, "type=\"Float32\" Name=\"density\"", 4 * n);
  if (has_p) point_data_xml += array_xml(in4, "type=\"Float32\" Name=\"pressure\"", 4 * n);
  if (has_kind) point_data_xml += array_xml(in4, "type=\"UInt8\" Name=\"kind\"", n);
  if (has_id) point_data_xml += array_xml(in4, "type=\"UInt32\" Name=\"id\"", 4 * n);
  std::string points_xml =
      array_xml(in4, "type=\"Float32\" Name=\"Points\" NumberOfComponents=\"3\"", 12 * n);
  std::string verts_xml = array_xml(in4, "type=\"Int64\" Name=\"connectivity\"", 8 * n);
  verts_xml += array_xml(in4, "type=\"Int64\" Name=\"offsets\"", 8 * n);

  std::string point_data_attrs;
  if (has_rho) {
    point_data_attrs += " Scalars=\"density\"";
  } else if (has_p) {
    point_data_attrs += " Scalars=\"pressure\"";
  }
  if (has_vel) point_data_attrs += " Vectors=\"velocity\"";

  std::string xml = absl::StrCat(
      "<?xml version=\"1.0\"?>\n",
      "<VTKFile type=\"PolyData\" version=\"1.0\" byte_order=\"LittleEndian\" "
      "header_type=\"UInt64\">\n",
      "  <PolyData>\n", "    <FieldData>\n",
      "      <DataArray type=\"Float64\" Name=\"TimeValue\" NumberOfTuples=\"1\" "
      "format=\"ascii\">",
      shortest(f.header.time()), "</DataArray>\n",
      "      <DataArray type=\"Int64\" Name=\"step\" NumberOfTuples=\"1\" format=\"ascii\">",
      f.header.step(), "</DataArray>\n", "    </FieldData>\n");
  absl::StrAppend(&xml, "    <Piece NumberOfPoints=\"", n, "\" NumberOfVerts=\"", n,
                  "\" NumberOfLines=\"0\" NumberOfStrips=\"0\" NumberOfPolys=\"0\">\n");
  if (!point_data_xml.empty()) {
    absl::StrAppend(&xml, "      <PointData", point_data_attrs, ">\n", point_data_xml,
                    "      </PointData>\n");
  }
  absl::StrAppend(&xml, "      <Points>\n", points_xml, "      </Points>\n", "      <Verts>\n",
                  verts_xml, "      </Verts>\n", "    </Piece>\n", "  </PolyData>\n",
                  "  <AppendedData encoding=\"raw\">\n   _");

  FileSink sink(path);
  SPH_RETURN_IF_ERROR(sink.open());
  sink.write(xml);
  const auto block_size = [&](int64_t bytes) {
    const uint64_t b = static_cast<uint64_t>(bytes);
    sink.write_le(&b, 1);
  };
  if (has_vel) {
    block_size(12 * n);
    write_vec3(sink, f.velocity, n, f.dimension);
  }
  if (has_rho) {
    block_size(4 * n);
    sink.write_le(f.density.data(), f.density.size());
  }
  if (has_p) {
    block_size(4 * n);
    sink.write_le(f.pressure.data(), f.pressure.size());
  }
  if (has_kind) {
    block_size(n);
    sink.write_le(f.kind.data(), f.kind.size());
  }
  if (has_id) {
    block_size(4 * n);
    sink.write_le(f.id.data(), f.id.size());
  }
  block_size(12 * n);
  write_vec3(sink, f.position, n, f.dimension);
  block_size(8 * n);
  write_iota64(sink, 0, n);
  block_size(8 * n);
  write_iota64(sink, 1, n);
  sink.write(std::string("\n  </AppendedData>\n</VTKFile>\n"));
  return sink.close();
}

// ---------------------------------------------------------------------------------------------
// PVD

PvdCollection::PvdCollection(std::string dir, std::string basename)
    : dir_(std::move(dir)), basename_(std::move(basename)) {}

void PvdCollection::add(double time, const std::string& vtp_file_name) {
  absl::StrAppend(&datasets_xml_, "    <DataSet timestep=\"", shortest(time),
                  "\" group=\"\" part=\"0\" file=\"", xml_escape(vtp_file_name), "\"/>\n");
  ++size_;
}

void PvdCollection::keep_first(size_t n) {
  if (n >= size_) return;
  size_t at = 0;  // each entry is one line
  for (size_t i = 0; i < n; ++i) at = datasets_xml_.find('\n', at) + 1;
  datasets_xml_.resize(at);
  size_ = n;
}

std::string PvdCollection::path() const {
  if (dir_.empty()) return absl::StrCat(basename_, ".pvd");
  if (dir_.back() == '/') return absl::StrCat(dir_, basename_, ".pvd");
  return absl::StrCat(dir_, "/", basename_, ".pvd");
}

absl::Status PvdCollection::write() const {
  std::string xml =
      "<?xml version=\"1.0\"?>\n"
      "<VTKFile type=\"Collection\" version=\"1.0\" byte_order=\"LittleEndian\" "
      "header_type=\"UInt64\">\n"
      "  <Collection>\n";
  absl::StrAppend(&xml, datasets_xml_, "  </Collection>\n</VTKFile>\n");
  FileSink sink(path());
  SPH_RETURN_IF_ERROR(sink.open());
  sink.write(xml);
  return sink.close();
}

// ---------------------------------------------------------------------------------------------
// PLY

absl::Status write_ply(const DecodedFrame& f, const std::string& path) {
  SPH_RETURN_IF_ERROR(check_decoded_frame(f));
  SPH_RETURN_IF_ERROR(require_positions(f, "ply"));
  const int64_t n = f.num_particles;
  const int dim = f.dimension;
  const bool has_vel = !f.velocity.empty(), has_rho = !f.density.empty(),
             has_p = !f.pressure.empty(), has_kind = !f.kind.empty(), has_id = !f.id.empty();

  std::string header =
      absl::StrCat("ply\nformat binary_little_endian 1.0\ncomment sphd frame step ",
                   f.header.step(), " time ", shortest(f.header.time()), "\nelement vertex ", n,
                   "\nproperty float x\nproperty float y\nproperty float z\n");
  size_t row = 12;
  if (has_vel) {
    header += "property float vx\nproperty float vy\nproperty float vz\n";
    row += 12;
  }
  if (has_rho) {
    header += "property float density\n";
    row += 4;
  }
  if (has_p) {
    header += "property float pressure\n";
    row += 4;
  }
  if (has_kind) {
    header += "property uchar kind\n";
    row += 1;
  }
  if (has_id) {
    header += "property uint id\n";
    row += 4;
  }
  header += "end_header\n";

  FileSink sink(path);
  SPH_RETURN_IF_ERROR(sink.open());
  sink.write(header);
  const int64_t per = static_cast<int64_t>(FileSink::kBufferBytes / row);
  for (int64_t i0 = 0; i0 < n; i0 += per) {
    const int64_t m = std::min(per, n - i0);
    char* p = sink.reserve(static_cast<size_t>(m) * row);
    for (int64_t i = i0; i < i0 + m; ++i) {
      const float* x = f.position.data() + dim * i;
      store_le(p, x[0]);
      store_le(p + 4, x[1]);
      store_le(p + 8, dim == 3 ? x[2] : 0.0f);
      p += 12;
      if (has_vel) {
        const float* v = f.velocity.data() + dim * i;
        store_le(p, v[0]);
        store_le(p + 4, v[1]);
        store_le(p + 8, dim == 3 ? v[2] : 0.0f);
        p += 12;
      }
      if (has_rho) store_le(p, f.density[i]), p += 4;
      if (has_p) store_le(p, f.pressure[i]), p += 4;
      if (has_kind) *p++ = static_cast<char>(f.kind[i]);
      if (has_id) store_le(p, f.id[i]), p += 4;
    }
    sink.commit(static_cast<size_t>(m) * row);
  }
  return sink.close();
}

// ---------------------------------------------------------------------------------------------
// CSV

absl::Status write_csv(const DecodedFrame& f, const std::string& path) {
  SPH_RETURN_IF_ERROR(check_decoded_frame(f));
  const int64_t n = f.num_particles;
  const int dim = f.dimension;
  const bool has_x = !f.position.empty(), has_vel = !f.velocity.empty(),
             has_rho = !f.density.empty(), has_p = !f.pressure.empty(), has_kind = !f.kind.empty(),
             has_id = !f.id.empty();

  std::vector<std::string> columns;
  if (has_x) {
    columns.insert(columns.end(), {"x", "y"});
    if (dim == 3) columns.push_back("z");
  }
  if (has_vel) {
    columns.insert(columns.end(), {"vx", "vy"});
    if (dim == 3) columns.push_back("vz");
  }
  if (has_rho) columns.push_back("density");
  if (has_p) columns.push_back("pressure");
  if (has_kind) columns.push_back("kind");
  if (has_id) columns.push_back("id");
  std::string header;
  for (size_t c = 0; c < columns.size(); ++c) absl::StrAppend(&header, c ? "," : "", columns[c]);
  header += "\n";

  FileSink sink(path);
  SPH_RETURN_IF_ERROR(sink.open());
  sink.write(header);
  if (columns.empty()) return sink.close();
  // A float is at most 15 characters as %.9g ("-1.23456789e-38"), an integer at most 10.
  constexpr size_t kMaxRow = 10 * 16 + 1;
  for (int64_t i = 0; i < n; ++i) {
    char* const start = sink.reserve(kMaxRow);
    char* p = start;
    char* const end = start + kMaxRow;
    const auto put_float = [&](float v) {
      p = std::to_chars(p, end, v, std::chars_format::general, 9).ptr;
      *p++ = ',';
    };
    const auto put_uint = [&](uint32_t v) {
      p = std::to_chars(p, end, v).ptr;
      *p++ = ',';
    };
    if (has_x) {
      for (int a = 0; a < dim; ++a) put_float(f.position[dim * i + a]);
    }
    if (has_vel) {
      for (int a = 0; a < dim; ++a) put_float(f.velocity[dim * i + a]);
    }
    if (has_rho) put_float(f.density[i]);
    if (has_p) put_float(f.pressure[i]);
    if (has_kind) put_uint(f.kind[i]);
    if (has_id) put_uint(f.id[i]);
    p[-1] = '\n';  // the last comma
    sink.commit(static_cast<size_t>(p - start));
  }
  return sink.close();
}

// ---------------------------------------------------------------------------------------------
// Raw stream

namespace {

constexpr char kRawMagic[4] = {'S', 'P', 'H', 'F'};
constexpr uint32_t kRawVersion = 1;
constexpr size_t kRawHeaderBytes = 64;
constexpr uint32_t kKnownFieldBits = (1u << v1::FIELD_POSITION) | (1u << v1::FIELD_VELOCITY) |
                                     (1u << v1::FIELD_DENSITY) | (1u << v1::FIELD_PRESSURE) |
                                     (1u << v1::FIELD_KIND) | (1u << v1::FIELD_ID);
constexpr int64_t kMaxRawParticles = int64_t{1} << 40;
constexpr size_t kReadPiece = size_t{1} << 20;

template <typename T>
T load_le(const char* p) {
  T v;
  std::memcpy(&v, p, sizeof(T));
  if constexpr (std::endian::native != std::endian::little) v = output_internal::byte_swap(v);
  return v;
}

// Writes `count` values little-endian, then zeros up to a multiple of 8 bytes.
template <typename T>
void write_raw_array(std::ostream& out, const std::vector<T>& v) {
  const int64_t bytes = static_cast<int64_t>(v.size() * sizeof(T));
  if constexpr (std::endian::native == std::endian::little || sizeof(T) == 1) {
    out.write(reinterpret_cast<const char*>(v.data()), bytes);
  } else {
    std::vector<char> tmp(std::min(v.size(), kReadPiece) * sizeof(T));
    for (size_t i0 = 0; i0 < v.size(); i0 += kReadPiece) {
      const size_t m = std::min(kReadPiece, v.size() - i0);
      for (size_t i = 0; i < m; ++i) store_le(tmp.data() + i * sizeof(T), v[i0 + i]);
      out.write(tmp.data(), static_cast<std::streamsize>(m * sizeof(T)));
    }
  }
  static constexpr char kZeros[8] = {};
  out.write(kZeros, pad8(bytes) - bytes);
}

// Reads `count` values (and the padding after them) into *v, in pieces, so that a header
// claiming more data than the stream holds costs only the memory of what is there.
template <typename T>
absl::Status read_raw_array(std::istream& in, int64_t count, const char* name, int64_t step,
                            std::vector<T>* v) {
  v->clear();
  const uint64_t total = static_cast<uint64_t>(count) * sizeof(T);
  uint64_t done = 0;
  while (done < total) {
    const size_t piece = static_cast<size_t>(std::min<uint64_t>(kReadPiece, total - done));
    v->resize(static_cast<size_t>((done + piece) / sizeof(T)));
    in.read(reinterpret_cast<char*>(v->data()) + done, static_cast<std::streamsize>(piece));
    if (static_cast<size_t>(in.gcount()) != piece) {
      return absl::DataLossError(absl::StrCat("raw frame stream: the frame at step ", step,
                                              " ends inside its ", name, " array (",
                                              done + in.gcount(), " of ", total, " bytes)"));
    }
    done += piece;
  }
  if constexpr (std::endian::native != std::endian::little && sizeof(T) > 1) {
    for (T& x : *v) x = output_internal::byte_swap(x);
  }
  const int64_t padding = pad8(static_cast<int64_t>(total)) - static_cast<int64_t>(total);
  if (padding > 0) {
    char pad[8];
    in.read(pad, padding);
    if (in.gcount() != padding) {
      return absl::DataLossError(absl::StrCat("raw frame stream: the frame at step ", step,
                                              " ends inside the padding after its ", name,
                                              " array"));
    }
  }
  return absl::OkStatus();
}

}  // namespace

absl::Status write_raw(const DecodedFrame& f, std::ostream& out) {
  SPH_RETURN_IF_ERROR(check_decoded_frame(f));
  uint32_t mask = 0;
  if (!f.position.empty()) mask |= 1u << v1::FIELD_POSITION;
  if (!f.velocity.empty()) mask |= 1u << v1::FIELD_VELOCITY;
  if (!f.density.empty()) mask |= 1u << v1::FIELD_DENSITY;
  if (!f.pressure.empty()) mask |= 1u << v1::FIELD_PRESSURE;
  if (!f.kind.empty()) mask |= 1u << v1::FIELD_KIND;
  if (!f.id.empty()) mask |= 1u << v1::FIELD_ID;

  char h[kRawHeaderBytes] = {};
  std::memcpy(h, kRawMagic, 4);
  store_le<uint32_t>(h + 4, kRawVersion);
  store_le<int64_t>(h + 8, f.header.step());
  store_le<double>(h + 16, f.header.time());
  store_le<int64_t>(h + 24, f.num_particles);
  store_le<uint32_t>(h + 32, static_cast<uint32_t>(f.dimension));
  store_le<uint32_t>(h + 36, mask);
  out.write(h, sizeof(h));
  write_raw_array(out, f.position);
  write_raw_array(out, f.velocity);
  write_raw_array(out, f.density);
  write_raw_array(out, f.pressure);
  write_raw_array(out, f.kind);
  write_raw_array(out, f.id);
  if (!out) return absl::DataLossError("raw frame stream: write failed");
  return absl::OkStatus();
}

absl::StatusOr<DecodedFrame> read_raw(std::istream& in) {
  char h[kRawHeaderBytes];
  in.read(h, sizeof(h));
  const auto got = static_cast<size_t>(in.gcount());
  if (got == 0) return absl::NotFoundError("raw frame stream: end of stream");
  if (got < sizeof(h)) {
    return absl::DataLossError(absl::StrCat("raw frame stream: truncated frame header (", got,
                                            " of ", sizeof(h), " bytes)"));
  }
  if (std::memcmp(h, kRawMagic, 4) != 0) {
    return absl::InvalidArgumentError("raw frame stream: bad magic (not an \"SPHF\" frame)");
  }
  const uint32_t version = load_le<uint32_t>(h + 4);
  if (version != kRawVersion) {
    return absl::InvalidArgumentError(
        absl::StrCat("raw frame stream: unsupported version ", version, " (this reader: 1)"));
  }
  DecodedFrame f;
  const int64_t step = load_le<int64_t>(h + 8);
  const int64_t n = load_le<int64_t>(h + 24);
  const uint32_t dim = load_le<uint32_t>(h + 32);
  const uint32_t mask = load_le<uint32_t>(h + 36);
  if (dim != 2 && dim != 3) {
    return absl::InvalidArgumentError(
        absl::StrCat("raw frame stream: dimension ", dim, " is not 2 or 3"));
  }
  if (n < 0 || n > kMaxRawParticles) {
    return absl::InvalidArgumentError(
        absl::StrCat("raw frame stream: num_particles ", n, " is out of range"));
  }
  if ((mask & ~kKnownFieldBits) != 0) {
    return absl::InvalidArgumentError(
        absl::StrFormat("raw frame stream: unknown field bits in mask 0x%x", mask));
  }
  f.header.set_step(step);
  f.header.set_time(load_le<double>(h + 16));
  f.header.set_num_particles(n);
  f.header.set_dimension(static_cast<int32_t>(dim));
  f.dimension = static_cast<int>(dim);
  f.num_particles = n;
  const auto has = [&](v1::Field field) { return (mask >> field) & 1u; };
  if (has(v1::FIELD_POSITION)) {
    SPH_RETURN_IF_ERROR(read_raw_array(in, n * dim, "position", step, &f.position));
  }
  if (has(v1::FIELD_VELOCITY)) {
    SPH_RETURN_IF_ERROR(read_raw_array(in, n * dim, "velocity", step, &f.velocity));
  }
  if (has(v1::FIELD_DENSITY)) {
    SPH_RETURN_IF_ERROR(read_raw_array(in, n, "density", step, &f.density));
  }
  if (has(v1::FIELD_PRESSURE)) {
    SPH_RETURN_IF_ERROR(read_raw_array(in, n, "pressure", step, &f.pressure));
  }
  if (has(v1::FIELD_KIND)) SPH_RETURN_IF_ERROR(read_raw_array(in, n, "kind", step, &f.kind));
  if (has(v1::FIELD_ID)) SPH_RETURN_IF_ERROR(read_raw_array(in, n, "id", step, &f.id));
  return f;
}

std::string frame_file_name(int64_t frame_index, const std::string& ext) {
  const bool dot = !ext.empty() && ext.front() != '.';
  return absl::StrFormat("frame_%06d%s%s", frame_index, dot ? "." : "", ext);
}

}  // namespace sph::client
