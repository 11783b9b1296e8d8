#include "client/output/surface_writers.h"

#include <algorithm>
#include <charconv>
#include <cstdio>
#include <string>
#include <vector>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "client/output/file_sink.h"
#include "client/output/frame_writers.h"

namespace sph::client {
namespace {

using output_internal::FileSink;
using output_internal::store_le;

std::string shortest(double v) {
  char buf[32];
  const auto r = std::to_chars(buf, buf + sizeof(buf), v);
  return std::string(buf, r.ptr);
}

// The surface's vertices as x, y, z floats (z = 0 in 2D).
void write_points3(FileSink& sink, const DecodedFrame& f) {
  const int d = f.dimension;
  const int64_t n = f.num_surface_vertices();
  for (int64_t i = 0; i < n; ++i) {
    char* p = sink.reserve(12);
    store_le(p, f.surface_vertices[i * d]);
    store_le(p + 4, f.surface_vertices[i * d + 1]);
    store_le(p + 8, d == 3 ? f.surface_vertices[i * d + 2] : 0.0f);
    sink.commit(12);
  }
}

}  // namespace

absl::Status check_decoded_surface(const DecodedFrame& f) {
  if (!f.has_surface) return absl::InvalidArgumentError("the frame has no surface");
  if (f.dimension != 2 && f.dimension != 3) {
    return absl::InvalidArgumentError(absl::StrCat("dimension ", f.dimension, " is not 2 or 3"));
  }
  const size_t d = static_cast<size_t>(f.dimension);
  if (f.surface_vertices.size() % d != 0 || f.surface_faces.size() % d != 0) {
    return absl::InvalidArgumentError(
        absl::StrCat("surface: ", f.surface_vertices.size(), " vertex values and ",
                     f.surface_faces.size(), " face indices, not multiples of the dimension ", d));
  }
  const uint64_t nv = f.surface_vertices.size() / d;
  for (size_t i = 0; i < f.surface_faces.size(); ++i) {
    if (f.surface_faces[i] >= nv) {
      return absl::InvalidArgumentError(absl::StrCat("surface: face ", i / d, " has vertex index ",
                                                     f.surface_faces[i], ", not below ", nv));
    }
  }
  return absl::OkStatus();
}

absl::Status write_surface_vtp(const DecodedFrame& f, const std::string& path) {
  if (absl::Status st = check_decoded_surface(f); !st.ok()) return st;
  const int64_t nv = f.num_surface_vertices(), nf = f.num_surface_faces();
  const int per = f.dimension;  // vertices per face
  const char* cells = f.dimension == 3 ? "Polys" : "Lines";
  int64_t offset = 0;
  auto array_xml = [&](const std::string& attributes, int64_t bytes) {
    std::string s = absl::StrCat("        <DataArray ", attributes,
                                 " format=\"appended\" offset=\"", offset, "\"/>\n");
    offset += 8 + bytes;
    return s;
  };
  const std::string points =
      array_xml("type=\"Float32\" Name=\"Points\" NumberOfComponents=\"3\"", 12 * nv);
  const std::string conn = array_xml("type=\"Int64\" Name=\"connectivity\"", 8 * per * nf);
  const std::string offs = array_xml("type=\"Int64\" Name=\"offsets\"", 8 * nf);
  std::string xml = absl::StrCat(
      "<?xml version=\"1.0\"?>\n",
      "<VTKFile type=\"PolyData\" version=\"1.0\" byte_order=\"LittleEndian\" "
      "header_type=\"UInt64\">\n",
      "  <PolyData>\n    <FieldData>\n",
      "      <DataArray type=\"Float64\" Name=\"TimeValue\" NumberOfTuples=\"1\" "
      "format=\"ascii\">",
      shortest(f.header.time()), "</DataArray>\n",
      "      <DataArray type=\"Int64\" Name=\"step\" NumberOfTuples=\"1\" format=\"ascii\">",
      f.header.step(), "</DataArray>\n    </FieldData>\n");
  absl::StrAppend(&xml, "    <Piece NumberOfPoints=\"", nv,
                  "\" NumberOfVerts=\"0\" NumberOfLines=\"", f.dimension == 2 ? nf : 0,
                  "\" NumberOfStrips=\"0\" NumberOfPolys=\"", f.dimension == 3 ? nf : 0, "\">\n",
                  "      <Points>\n", points, "      </Points>\n", "      <", cells, ">\n", conn,
                  offs, "      </", cells, ">\n", "    </Piece>\n  </PolyData>\n",
                  "  <AppendedData encoding=\"raw\">\n   _");
  FileSink sink(path);
  if (absl::Status st = sink.open(); !st.ok()) return st;
  sink.write(xml);
  auto block_size = [&](int64_t bytes) {
    const uint64_t b = static_cast<uint64_t>(bytes);
    sink.write_le(&b, 1);
  };
  block_size(12 * nv);
  write_points3(sink, f);
  block_size(8 * per * nf);
  for (uint32_t v : f.surface_faces) {
    const int64_t w = v;
    sink.write_le(&w, 1);
  }
  block_size(8 * nf);
  for (int64_t k = 1; k <= nf; ++k) {
    const int64_t w = k * per;
    sink.write_le(&w, 1);
  }
  sink.write(std::string("\n  </AppendedData>\n</VTKFile>\n"));
  return sink.close();
}

absl::Status write_surface_ply(const DecodedFrame& f, const std::string& path) {
  if (absl::Status st = check_decoded_surface(f); !st.ok()) return st;
  const int64_t nv = f.num_surface_vertices(), nf = f.num_surface_faces();
  std::string header =
      absl::StrCat("ply\nformat binary_little_endian 1.0\ncomment sphd surface step ",
                   f.header.step(), " time ", shortest(f.header.time()), "\nelement vertex ", nv,
                   "\nproperty float x\nproperty float y\nproperty float z\n");
  if (f.dimension == 3) {
    absl::StrAppend(&header, "element face ", nf, "\nproperty list uchar uint vertex_indices\n");
  } else {
    absl::StrAppend(&header, "element edge ", nf,
                    "\nproperty uint vertex1\nproperty uint vertex2\n");
  }
  header += "end_header\n";
  FileSink sink(path);
  if (absl::Status st = sink.open(); !st.ok()) return st;
  sink.write(header);
  write_points3(sink, f);
  const int per = f.dimension;
  for (int64_t k = 0; k < nf; ++k) {
    if (per == 3) {
      const uint8_t three = 3;
      sink.write_le(&three, 1);
    }
    sink.write_le(f.surface_faces.data() + k * per, static_cast<size_t>(per));
  }
  return sink.close();
}

absl::Status write_surface_obj(const DecodedFrame& f, const std::string& path) {
  if (absl::Status st = check_decoded_surface(f); !st.ok()) return st;
  FileSink sink(path);
  if (absl::Status st = sink.open(); !st.ok()) return st;
  sink.write(absl::StrCat("# sphd surface step ", f.header.step(), " time ",
                          shortest(f.header.time()), "\n"));
  const int d = f.dimension;
  char line[96];
  for (int64_t i = 0; i < f.num_surface_vertices(); ++i) {
    const float* v = f.surface_vertices.data() + i * d;
    const int len =
        std::snprintf(line, sizeof line, "v %.9g %.9g %.9g\n", v[0], v[1], d == 3 ? v[2] : 0.0f);
    sink.write(line, static_cast<size_t>(len));
  }
  for (int64_t k = 0; k < f.num_surface_faces(); ++k) {
    const uint32_t* t = f.surface_faces.data() + k * d;
    const int len =
        d == 3 ? std::snprintf(line, sizeof line, "f %u %u %u\n", t[0] + 1, t[1] + 1, t[2] + 1)
               : std::snprintf(line, sizeof line, "l %u %u\n", t[0] + 1, t[1] + 1);
    sink.write(line, static_cast<size_t>(len));
  }
  return sink.close();
}

std::string surface_file_name(int64_t frame_index, const std::string& ext) {
  std::string name = frame_file_name(frame_index, ext);
  return "surface" + name.substr(name.find('_'));
}

}  // namespace sph::client
