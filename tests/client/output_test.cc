// Frame writers and the PNG renderer: hand-built 2D and 3D frames with and without each field,
// checked for layout (VTP appended offsets, PLY size, CSV columns, PNG chunks and pixels), the
// raw stream's round trip, and errors for bad frames, bad paths and garbled raw input.
#include <gtest/gtest.h>
#include <unistd.h>
#include <zlib.h>

#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <random>
#include <regex>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_split.h"
#include "client/output/frame_writers.h"
#include "client/output/png_render.h"

namespace sph::client {
namespace {

namespace fs = std::filesystem;

// Which fields a test frame carries.
struct Fields {
  bool position = true, velocity = true, density = true, pressure = true, kind = true, id = true;
};

Fields all_fields() { return Fields{}; }

// A lattice of n particles in [0, 1)^dim with distinct, exactly known values.
DecodedFrame make_frame(int dim, int64_t n, Fields f = all_fields(), int64_t step = 7,
                        double time = 0.125) {
  DecodedFrame fr;
  fr.dimension = dim;
  fr.num_particles = n;
  fr.header.set_step(step);
  fr.header.set_time(time);
  fr.header.set_num_particles(n);
  fr.header.set_dimension(dim);
  for (int64_t i = 0; i < n; ++i) {
    for (int a = 0; a < dim; ++a) {
      if (f.position) fr.position.push_back(static_cast<float>(((i * (a + 3)) % 97) / 97.0));
      if (f.velocity) fr.velocity.push_back(static_cast<float>(0.5 * a - 0.001 * i));
    }
    if (f.density) fr.density.push_back(1000.0f + 0.25f * i);
    if (f.pressure) fr.pressure.push_back(-3.5f + 0.1f * i);
    if (f.kind) fr.kind.push_back(static_cast<uint8_t>(i % 5 == 0));
    if (f.id) fr.id.push_back(static_cast<uint32_t>(1000 + i));
  }
  return fr;
}

// Every subset that drops one field (positions kept) and the frame with positions only.
std::vector<std::pair<std::string, Fields>> field_subsets() {
  std::vector<std::pair<std::string, Fields>> v = {{"all", all_fields()}};
  Fields f;
  f = all_fields(), f.velocity = false, v.push_back({"no velocity", f});
  f = all_fields(), f.density = false, v.push_back({"no density", f});
  f = all_fields(), f.pressure = false, v.push_back({"no pressure", f});
  f = all_fields(), f.kind = false, v.push_back({"no kind", f});
  f = all_fields(), f.id = false, v.push_back({"no id", f});
  f = Fields{true, false, false, false, false, false}, v.push_back({"position only", f});
  return v;
}

std::string read_file(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

template <typename T>
T load(const std::string& s, size_t at) {
  T v;
  std::memcpy(&v, s.data() + at, sizeof(T));
  return v;
}

uint32_t load_be32(const std::string& s, size_t at) {
  const auto* u = reinterpret_cast<const unsigned char*>(s.data() + at);
  return (uint32_t{u[0]} << 24) | (uint32_t{u[1]} << 16) | (uint32_t{u[2]} << 8) | u[3];
}

class OutputTest : public ::testing::Test {
 protected:
  void SetUp() override {
    std::string tmpl = (fs::temp_directory_path() / "sph_output_test_XXXXXX").string();
    ASSERT_NE(mkdtemp(tmpl.data()), nullptr);
    dir_ = tmpl;
  }
  void TearDown() override { fs::remove_all(dir_); }
  std::string path(const std::string& name) const { return (fs::path(dir_) / name).string(); }
  // Names of the files in the directory (no temporary file may stay behind).
  std::set<std::string> listing() const {
    std::set<std::string> s;
    for (const auto& e : fs::directory_iterator(dir_)) s.insert(e.path().filename().string());
    return s;
  }

  std::string dir_;
};

// ---------------------------------------------------------------------------------------------
// VTP

struct VtpArray {
  std::string name, type;
  int components = 1;
  int64_t offset = 0;
};

// The DataArrays of a .vtp's XML part that point into the appended section.
std::vector<VtpArray> appended_arrays(const std::string& xml) {
  std::vector<VtpArray> out;
  const std::regex tag(R"(<DataArray ([^>]*)/>)");
  for (auto it = std::sregex_iterator(xml.begin(), xml.end(), tag); it != std::sregex_iterator();
       ++it) {
    const std::string attrs = (*it)[1];
    std::smatch m;
    VtpArray a;
    if (std::regex_search(attrs, m, std::regex(R"re(Name="([^"]*)")re"))) a.name = m[1];
    if (std::regex_search(attrs, m, std::regex(R"re(type="([^"]*)")re"))) a.type = m[1];
    if (std::regex_search(attrs, m, std::regex(R"re(NumberOfComponents="(\d+)")re"))) {
      a.components = std::stoi(m[1]);
    }
    EXPECT_NE(attrs.find("format=\"appended\""), std::string::npos) << attrs;
    if (std::regex_search(attrs, m, std::regex(R"re(offset="(\d+)")re"))) {
      a.offset = std::stoll(m[1]);
    }
    out.push_back(a);
  }
  return out;
}

size_t type_size(const std::string& t) {
  if (t == "Float32" || t == "UInt32") return 4;
  if (t == "Int64" || t == "Float64") return 8;
  if (t == "UInt8") return 1;
  ADD_FAILURE() << "unexpected type " << t;
  return 0;
}

// Checks the file's structure and returns (array name -> its bytes in the appended section).
std::map<std::string, std::string> check_vtp(const std::string& file, int64_t n,
                                             const std::vector<std::string>& point_data) {
  const std::string marker = "<AppendedData encoding=\"raw\">\n   _";
  const size_t at = file.find(marker);
  EXPECT_NE(at, std::string::npos);
  if (at == std::string::npos) return {};
  const std::string xml = file.substr(0, at);
  EXPECT_EQ(xml.rfind("<?xml version=\"1.0\"?>\n", 0), 0u);
  EXPECT_NE(xml.find("<VTKFile type=\"PolyData\" version=\"1.0\" byte_order=\"LittleEndian\" "
                     "header_type=\"UInt64\">"),
            std::string::npos);
  EXPECT_NE(xml.find(absl::StrCat("NumberOfPoints=\"", n, "\" NumberOfVerts=\"", n, "\"")),
            std::string::npos);
  // Balanced elements.
  for (const char* e : {"PolyData", "FieldData", "Piece", "Points", "Verts"}) {
    EXPECT_EQ(xml.find(absl::StrCat("<", e, ">")) != std::string::npos ||
                  xml.find(absl::StrCat("<", e, " ")) != std::string::npos,
              true)
        << e;
    EXPECT_NE(xml.find(absl::StrCat("</", e, ">")), std::string::npos) << e;
  }
  EXPECT_EQ(xml.find("<PointData") != std::string::npos, !point_data.empty());
  EXPECT_EQ(xml.find("</PointData>") != std::string::npos, !point_data.empty());
  EXPECT_NE(xml.find("Name=\"TimeValue\""), std::string::npos);
  EXPECT_NE(xml.find("Name=\"step\""), std::string::npos);
  const std::string tail = "\n  </AppendedData>\n</VTKFile>\n";
  EXPECT_EQ(file.substr(file.size() - tail.size()), tail);

  const std::vector<VtpArray> arrays = appended_arrays(xml);
  std::vector<std::string> names;
  for (const auto& a : arrays) names.push_back(a.name);
  // Document order, which is also the order of the appended blocks.
  std::vector<std::string> want = point_data;
  want.insert(want.end(), {"Points", "connectivity", "offsets"});
  EXPECT_EQ(names, want);

  // Offsets: each block is a UInt64 byte count and the data, packed one after the other, the
  // last ending where the closing tags begin.
  const size_t base = at + marker.size();
  const size_t data_end = file.size() - tail.size();
  int64_t expect_offset = 0;
  std::map<std::string, std::string> blocks;
  for (const auto& a : arrays) {
    EXPECT_EQ(a.offset, expect_offset) << a.name;
    if (base + a.offset + 8 > data_end) {
      ADD_FAILURE() << a.name << " past the end";
      return blocks;
    }
    const uint64_t bytes = load<uint64_t>(file, base + a.offset);
    EXPECT_EQ(bytes, n * a.components * type_size(a.type)) << a.name;
    blocks[a.name] = file.substr(base + a.offset + 8, bytes);
    expect_offset = a.offset + 8 + static_cast<int64_t>(bytes);
  }
  EXPECT_EQ(base + expect_offset, data_end);
  return blocks;
}

TEST_F(OutputTest, VtpLayoutAndValues) {
  for (int dim : {2, 3}) {
    for (const auto& [label, fields] : field_subsets()) {
      SCOPED_TRACE(absl::StrCat(dim, "D ", label));
      const int64_t n = 37;
      const DecodedFrame fr = make_frame(dim, n, fields);
      const std::string p = path("f.vtp");
      ASSERT_TRUE(write_vtp(fr, p).ok());
      std::vector<std::string> pd;
      if (fields.velocity) pd.push_back("velocity");
      if (fields.density) pd.push_back("density");
      if (fields.pressure) pd.push_back("pressure");
      if (fields.kind) pd.push_back("kind");
      if (fields.id) pd.push_back("id");
      const std::string file = read_file(p);
      auto blocks = check_vtp(file, n, pd);
      ASSERT_EQ(blocks.count("Points"), 1u);
      for (int64_t i = 0; i < n; ++i) {
        for (int a = 0; a < 3; ++a) {
          const float want = a < dim ? fr.position[dim * i + a] : 0.0f;
          ASSERT_EQ(load<float>(blocks["Points"], 12 * i + 4 * a), want);
          if (fields.velocity) {
            const float wv = a < dim ? fr.velocity[dim * i + a] : 0.0f;
            ASSERT_EQ(load<float>(blocks["velocity"], 12 * i + 4 * a), wv);
          }
        }
        ASSERT_EQ(load<int64_t>(blocks["connectivity"], 8 * i), i);
        ASSERT_EQ(load<int64_t>(blocks["offsets"], 8 * i), i + 1);
        if (fields.density) {
          ASSERT_EQ(load<float>(blocks["density"], 4 * i), fr.density[i]);
        }
        if (fields.pressure) {
          ASSERT_EQ(load<float>(blocks["pressure"], 4 * i), fr.pressure[i]);
        }
        if (fields.kind) {
          ASSERT_EQ(static_cast<uint8_t>(blocks["kind"][i]), fr.kind[i]);
        }
        if (fields.id) {
          ASSERT_EQ(load<uint32_t>(blocks["id"], 4 * i), fr.id[i]);
        }
      }
      EXPECT_NE(file.find("format=\"ascii\">0.125</DataArray>"), std::string::npos);
      EXPECT_NE(file.find("format=\"ascii\">7</DataArray>"), std::string::npos);
    }
  }
  EXPECT_EQ(listing(), std::set<std::string>{"f.vtp"});
}

TEST_F(OutputTest, VtpEmptyFrame) {
  const DecodedFrame fr = make_frame(3, 0);
  ASSERT_TRUE(write_vtp(fr, path("e.vtp")).ok());
  check_vtp(read_file(path("e.vtp")), 0, {});
}

TEST_F(OutputTest, WritersRejectBadFrames) {
  DecodedFrame no_pos = make_frame(3, 4, Fields{false, true, true, true, true, true});
  EXPECT_EQ(write_vtp(no_pos, path("a.vtp")).code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(write_ply(no_pos, path("a.ply")).code(), absl::StatusCode::kInvalidArgument);
  EXPECT_TRUE(write_csv(no_pos, path("a.csv")).ok());  // CSV and raw do without positions

  DecodedFrame short_density = make_frame(2, 4);
  short_density.density.pop_back();
  for (const absl::Status& st :
       {write_vtp(short_density, path("b.vtp")), write_ply(short_density, path("b.ply")),
        write_csv(short_density, path("b.csv"))}) {
    EXPECT_EQ(st.code(), absl::StatusCode::kInvalidArgument);
    EXPECT_NE(st.message().find("density"), std::string::npos) << st;
  }
  std::ostringstream raw;
  EXPECT_EQ(write_raw(short_density, raw).code(), absl::StatusCode::kInvalidArgument);
  EXPECT_TRUE(raw.str().empty());

  DecodedFrame bad_dim = make_frame(2, 4);
  bad_dim.dimension = 4;
  EXPECT_EQ(check_decoded_frame(bad_dim).code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(listing(), (std::set<std::string>{"a.csv"}));
}

TEST_F(OutputTest, IoErrorsNameThePath) {
  const DecodedFrame fr = make_frame(3, 10);
  const std::string missing = path("no/such/dir/x.vtp");
  absl::Status st = write_vtp(fr, missing);
  EXPECT_EQ(st.code(), absl::StatusCode::kPermissionDenied);
  EXPECT_NE(st.message().find(missing), std::string::npos) << st;
  st = write_ply(fr, path("no/x.ply"));
  EXPECT_EQ(st.code(), absl::StatusCode::kPermissionDenied);
  st = write_csv(fr, path("no/x.csv"));
  EXPECT_EQ(st.code(), absl::StatusCode::kPermissionDenied);
  st = render_png(fr, {0, 0, 0}, {1, 1, 1}, RenderOptions{}, path("no/x.png"));
  EXPECT_EQ(st.code(), absl::StatusCode::kPermissionDenied);
  PvdCollection pvd(path("no"), "run");
  EXPECT_EQ(pvd.write().code(), absl::StatusCode::kPermissionDenied);

  // The target is a directory: the temporary file is written but cannot replace it.
  const std::string is_dir = path("d.vtp");
  fs::create_directory(is_dir);
  st = write_vtp(fr, is_dir);
  EXPECT_EQ(st.code(), absl::StatusCode::kDataLoss);
  EXPECT_NE(st.message().find(is_dir), std::string::npos) << st;
  EXPECT_EQ(listing(), std::set<std::string>{"d.vtp"});  // no temporary file left
}

// ---------------------------------------------------------------------------------------------
// PVD

TEST_F(OutputTest, PvdListsEveryFrameInOrder) {
  PvdCollection pvd(dir_, "run");
  EXPECT_EQ(pvd.path(), path("run.pvd"));
  const std::vector<double> times = {0, 0.001, 0.1, 1.0 / 3, 2.5, 10};
  for (size_t k = 0; k < times.size(); ++k) {
    pvd.add(times[k], frame_file_name(static_cast<int64_t>(k), "vtp"));
    ASSERT_TRUE(pvd.write().ok());  // after every frame
    const std::string xml = read_file(pvd.path());
    EXPECT_EQ(xml.rfind("<?xml version=\"1.0\"?>\n<VTKFile type=\"Collection\"", 0), 0u);
    EXPECT_NE(xml.find("</Collection>\n</VTKFile>\n"), std::string::npos);
    const std::regex ds(R"re(<DataSet timestep="([^"]*)" group="" part="0" file="([^"]*)"/>)re");
    size_t count = 0;
    for (auto it = std::sregex_iterator(xml.begin(), xml.end(), ds); it != std::sregex_iterator();
         ++it, ++count) {
      ASSERT_LT(count, times.size());
      EXPECT_EQ(std::stod((*it)[1]), times[count]);  // exact: shortest round-trip text
      EXPECT_EQ((*it)[2], frame_file_name(static_cast<int64_t>(count), ".vtp"));
    }
    EXPECT_EQ(count, k + 1);
  }
  EXPECT_EQ(listing(), std::set<std::string>{"run.pvd"});

  PvdCollection odd("", "a&b");
  EXPECT_EQ(odd.path(), "a&b.pvd");
}

TEST(FrameFileName, Pads) {
  EXPECT_EQ(frame_file_name(42, "vtp"), "frame_000042.vtp");
  EXPECT_EQ(frame_file_name(0, ".png"), "frame_000000.png");
  EXPECT_EQ(frame_file_name(1234567, "ply"), "frame_1234567.ply");
}

// ---------------------------------------------------------------------------------------------
// PLY

TEST_F(OutputTest, PlyHeaderAndSize) {
  for (int dim : {2, 3}) {
    for (const auto& [label, fields] : field_subsets()) {
      SCOPED_TRACE(absl::StrCat(dim, "D ", label));
      const int64_t n = 29;
      const DecodedFrame fr = make_frame(dim, n, fields, 42, 0.5);
      const std::string p = path("f.ply");
      ASSERT_TRUE(write_ply(fr, p).ok());
      const std::string file = read_file(p);
      const size_t end = file.find("end_header\n");
      ASSERT_NE(end, std::string::npos);
      const size_t header_bytes = end + std::strlen("end_header\n");
      std::vector<std::string> lines = absl::StrSplit(file.substr(0, end), '\n');
      lines.pop_back();  // the empty piece before end_header
      std::vector<std::string> want = {"ply",
                                       "format binary_little_endian 1.0",
                                       "comment sphd frame step 42 time 0.5",
                                       absl::StrCat("element vertex ", n),
                                       "property float x",
                                       "property float y",
                                       "property float z"};
      size_t row = 12;
      if (fields.velocity) {
        want.insert(want.end(), {"property float vx", "property float vy", "property float vz"});
        row += 12;
      }
      if (fields.density) want.push_back("property float density"), row += 4;
      if (fields.pressure) want.push_back("property float pressure"), row += 4;
      if (fields.kind) want.push_back("property uchar kind"), row += 1;
      if (fields.id) want.push_back("property uint id"), row += 4;
      EXPECT_EQ(lines, want);
      ASSERT_EQ(file.size(), header_bytes + n * row);
      // The last particle's row.
      const size_t at = header_bytes + (n - 1) * row;
      const int64_t i = n - 1;
      EXPECT_EQ(load<float>(file, at), fr.position[dim * i]);
      EXPECT_EQ(load<float>(file, at + 4), fr.position[dim * i + 1]);
      EXPECT_EQ(load<float>(file, at + 8), dim == 3 ? fr.position[dim * i + 2] : 0.0f);
      size_t off = at + 12;
      if (fields.velocity) {
        EXPECT_EQ(load<float>(file, off + 4), fr.velocity[dim * i + 1]);
        EXPECT_EQ(load<float>(file, off + 8), dim == 3 ? fr.velocity[dim * i + 2] : 0.0f);
        off += 12;
      }
      if (fields.density) {
        EXPECT_EQ(load<float>(file, off), fr.density[i]);
        off += 4;
      }
      if (fields.pressure) {
        EXPECT_EQ(load<float>(file, off), fr.pressure[i]);
        off += 4;
      }
      if (fields.kind) {
        EXPECT_EQ(static_cast<uint8_t>(file[off]), fr.kind[i]);
        off += 1;
      }
      if (fields.id) {
        EXPECT_EQ(load<uint32_t>(file, off), fr.id[i]);
        off += 4;
      }
      EXPECT_EQ(off, file.size());
    }
  }
}

// ---------------------------------------------------------------------------------------------
// CSV

TEST_F(OutputTest, CsvColumnsAndRows) {
  for (int dim : {2, 3}) {
    for (auto [label, fields] : field_subsets()) {
      SCOPED_TRACE(absl::StrCat(dim, "D ", label));
      const int64_t n = 23;
      const DecodedFrame fr = make_frame(dim, n, fields);
      const std::string p = path("f.csv");
      ASSERT_TRUE(write_csv(fr, p).ok());
      const std::string file = read_file(p);
      ASSERT_FALSE(file.empty());
      EXPECT_EQ(file.back(), '\n');
      std::vector<std::string> lines = absl::StrSplit(file, '\n');
      lines.pop_back();
      ASSERT_EQ(lines.size(), static_cast<size_t>(n + 1));
      std::string want = dim == 3 ? "x,y,z" : "x,y";
      if (fields.velocity) want += dim == 3 ? ",vx,vy,vz" : ",vx,vy";
      if (fields.density) want += ",density";
      if (fields.pressure) want += ",pressure";
      if (fields.kind) want += ",kind";
      if (fields.id) want += ",id";
      EXPECT_EQ(lines[0], want);
      const size_t columns = std::vector<std::string>(absl::StrSplit(want, ',')).size();
      for (int64_t i = 0; i < n; ++i) {
        std::vector<std::string> cells = absl::StrSplit(lines[i + 1], ',');
        ASSERT_EQ(cells.size(), columns) << lines[i + 1];
        // %.9g reads back as the same float.
        EXPECT_EQ(std::strtof(cells[0].c_str(), nullptr), fr.position[dim * i]);
        if (fields.id) {
          EXPECT_EQ(cells.back(), absl::StrCat(fr.id[i]));
        }
      }
    }
  }
  // %.9g exactly as printf writes it.
  DecodedFrame fr = make_frame(2, 1, Fields{true, false, true, false, false, false});
  fr.position = {0.1f, -1.0e-30f};
  fr.density = {123456789.0f};
  ASSERT_TRUE(write_csv(fr, path("g.csv")).ok());
  char want[128];
  std::snprintf(want, sizeof(want), "x,y,density\n%.9g,%.9g,%.9g\n", 0.1f, -1.0e-30f, 123456789.0f);
  EXPECT_EQ(read_file(path("g.csv")), want);
}

// ---------------------------------------------------------------------------------------------
// Raw stream

void expect_same(const DecodedFrame& a, const DecodedFrame& b) {
  EXPECT_EQ(a.dimension, b.dimension);
  EXPECT_EQ(a.num_particles, b.num_particles);
  EXPECT_EQ(a.header.step(), b.header.step());
  EXPECT_EQ(a.header.time(), b.header.time());
  EXPECT_EQ(a.position, b.position);
  EXPECT_EQ(a.velocity, b.velocity);
  EXPECT_EQ(a.density, b.density);
  EXPECT_EQ(a.pressure, b.pressure);
  EXPECT_EQ(a.kind, b.kind);
  EXPECT_EQ(a.id, b.id);
}

TEST(RawStream, RoundTripExact) {
  std::vector<DecodedFrame> frames;
  for (int dim : {2, 3}) {
    for (int64_t n : {0, 1, 3, 250}) {
      for (const auto& [label, fields] : field_subsets()) {
        frames.push_back(make_frame(dim, n, fields, 1000 * dim + n, 0.1 * n + 1e-9));
      }
    }
  }
  frames.push_back(make_frame(3, 5, Fields{false, false, true, false, false, false}));
  std::stringstream stream;
  for (const auto& f : frames) ASSERT_TRUE(write_raw(f, stream).ok());
  // Sizes: 64 + padded arrays.
  size_t total = 0;
  for (const auto& f : frames) {
    total += 64;
    for (size_t bytes : {f.position.size() * 4, f.velocity.size() * 4, f.density.size() * 4,
                         f.pressure.size() * 4, f.kind.size(), f.id.size() * 4}) {
      total += (bytes + 7) / 8 * 8;
    }
  }
  EXPECT_EQ(stream.str().size(), total);
  for (const auto& f : frames) {
    absl::StatusOr<DecodedFrame> got = read_raw(stream);
    ASSERT_TRUE(got.ok()) << got.status();
    expect_same(*got, f);
  }
  EXPECT_EQ(read_raw(stream).status().code(), absl::StatusCode::kNotFound);
}

TEST(RawStream, HeaderLayout) {
  DecodedFrame f = make_frame(3, 3, Fields{true, false, false, true, true, false}, -5, 2.5);
  std::ostringstream out;
  ASSERT_TRUE(write_raw(f, out).ok());
  const std::string s = out.str();
  EXPECT_EQ(s.substr(0, 4), "SPHF");
  EXPECT_EQ(load<uint32_t>(s, 4), 1u);
  EXPECT_EQ(load<int64_t>(s, 8), -5);
  EXPECT_EQ(load<double>(s, 16), 2.5);
  EXPECT_EQ(load<int64_t>(s, 24), 3);
  EXPECT_EQ(load<uint32_t>(s, 32), 3u);
  EXPECT_EQ(load<uint32_t>(s, 36), (1u << 1) | (1u << 4) | (1u << 5));
  EXPECT_EQ(s.substr(40, 24), std::string(24, '\0'));
  // position 36 bytes -> 40, pressure 12 -> 16, kind 3 -> 8.
  EXPECT_EQ(s.size(), 64u + 40 + 16 + 8);
  EXPECT_EQ(load<float>(s, 64 + 4 * 8), f.position[8]);
  EXPECT_EQ(load<float>(s, 64 + 40), f.pressure[0]);
  EXPECT_EQ(static_cast<uint8_t>(s[64 + 40 + 16]), f.kind[0]);
  EXPECT_EQ(s.substr(64 + 40 + 16 + 3, 5), std::string(5, '\0'));
}

TEST(RawStream, TruncatedInputIsDataLoss) {
  std::ostringstream out;
  ASSERT_TRUE(write_raw(make_frame(3, 9), out).ok());
  const std::string s = out.str();
  for (size_t len = 1; len < s.size(); ++len) {
    std::istringstream in(s.substr(0, len));
    EXPECT_EQ(read_raw(in).status().code(), absl::StatusCode::kDataLoss) << len;
  }
  std::istringstream empty("");
  EXPECT_EQ(read_raw(empty).status().code(), absl::StatusCode::kNotFound);
}

TEST(RawStream, GarbledHeadersAreErrors) {
  std::ostringstream out;
  ASSERT_TRUE(write_raw(make_frame(2, 4), out).ok());
  const std::string good = out.str();
  const auto with = [&](size_t at, auto value) {
    std::string s = good;
    std::memcpy(s.data() + at, &value, sizeof(value));
    return s;
  };
  const auto code_of = [](const std::string& s) {
    std::istringstream in(s);
    return read_raw(in).status().code();
  };
  EXPECT_EQ(code_of(with(0, uint32_t{0x53504846})), absl::StatusCode::kInvalidArgument);  // FHPS
  EXPECT_EQ(code_of(with(4, uint32_t{2})), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(code_of(with(32, uint32_t{4})), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(code_of(with(32, uint32_t{0})), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(code_of(with(36, uint32_t{1})), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(code_of(with(36, uint32_t{1u << 7})), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(code_of(with(24, int64_t{-1})), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(code_of(with(24, int64_t{1} << 50)), absl::StatusCode::kInvalidArgument);
  // A header claiming 2^39 particles over a few bytes of data: DATA_LOSS after reading what is
  // there, without reserving the claimed terabytes.
  EXPECT_EQ(code_of(with(24, int64_t{1} << 39)), absl::StatusCode::kDataLoss);

  // Random corruption: an error or a frame, never a crash.
  std::mt19937 rng(3);
  for (int trial = 0; trial < 2000; ++trial) {
    std::string s = good;
    const int flips = 1 + static_cast<int>(rng() % 4);
    for (int k = 0; k < flips; ++k) s[rng() % s.size()] ^= static_cast<char>(1 + rng() % 255);
    std::istringstream in(s);
    while (true) {
      absl::StatusOr<DecodedFrame> f = read_raw(in);
      if (!f.ok()) break;
      EXPECT_TRUE(check_decoded_frame(*f).ok());
    }
  }
}

// ---------------------------------------------------------------------------------------------
// PNG

struct Png {
  uint32_t width = 0, height = 0;
  std::string pixels;  // RGB rows, filter bytes removed
};

// Parses and checks a PNG file: signature, chunk CRCs, IHDR, one or more IDATs, IEND.
Png decode_png(const std::string& file) {
  Png png;
  EXPECT_EQ(file.substr(0, 8), std::string("\x89PNG\r\n\x1a\n", 8));
  size_t at = 8;
  std::string idat;
  bool ihdr = false, iend = false;
  while (at + 12 <= file.size()) {
    const uint32_t len = load_be32(file, at);
    const std::string type = file.substr(at + 4, 4);
    if (at + 12 + len > file.size()) {
      ADD_FAILURE() << "chunk " << type << " past the end";
      return png;
    }
    const std::string data = file.substr(at + 8, len);
    const uint32_t crc = static_cast<uint32_t>(
        crc32(0, reinterpret_cast<const Bytef*>(file.data() + at + 4), 4 + len));
    EXPECT_EQ(load_be32(file, at + 8 + len), crc) << type;
    if (type == "IHDR") {
      EXPECT_EQ(at, 8u);
      EXPECT_EQ(len, 13u);
      png.width = load_be32(data, 0);
      png.height = load_be32(data, 4);
      EXPECT_EQ(data.substr(8), std::string("\x08\x02\x00\x00\x00", 5));
      ihdr = true;
    } else if (type == "IDAT") {
      idat += data;
    } else if (type == "IEND") {
      iend = true;
      EXPECT_EQ(at + 12, file.size());
    }
    at += 12 + len;
  }
  EXPECT_TRUE(ihdr && iend && !idat.empty());
  const size_t row = png.width * 3;
  std::string raw(png.height * (row + 1) + 16, '\0');
  uLongf raw_len = raw.size();
  EXPECT_EQ(uncompress(reinterpret_cast<Bytef*>(raw.data()), &raw_len,
                       reinterpret_cast<const Bytef*>(idat.data()), idat.size()),
            Z_OK);
  EXPECT_EQ(raw_len, png.height * (row + 1));
  for (uint32_t y = 0; y < png.height && raw_len == png.height * (row + 1); ++y) {
    EXPECT_EQ(raw[y * (row + 1)], '\0');  // filter type None
    png.pixels += raw.substr(y * (row + 1) + 1, row);
  }
  return png;
}

std::array<int, 3> pixel(const Png& png, int x, int y) {
  const size_t at = (static_cast<size_t>(y) * png.width + x) * 3;
  return {static_cast<uint8_t>(png.pixels[at]), static_cast<uint8_t>(png.pixels[at + 1]),
          static_cast<uint8_t>(png.pixels[at + 2])};
}

constexpr std::array<int, 3> kWhitePx = {255, 255, 255};

// Where a point of the unit box lands in an 800 x 600 render with a colour bar: 12 px margins,
// a 20 px text row on top, a 92 px panel on the right, the 556 px square box centred in the
// 684 x 556 plot area.
std::pair<int, int> unit_box_pixel(double u, double v) {
  return {static_cast<int>(76 + 556 * u), static_cast<int>(32 + 556 * (1 - v))};
}

TEST_F(OutputTest, PngRender2D) {
  DecodedFrame fr = make_frame(2, 300);
  ASSERT_TRUE(render_png(fr, {0, 0, 0}, {1, 1, 0}, RenderOptions{}, path("a.png")).ok());
  const std::string file = read_file(path("a.png"));
  const Png png = decode_png(file);
  EXPECT_EQ(png.width, 800u);
  EXPECT_EQ(png.height, 600u);
  ASSERT_EQ(png.pixels.size(), 800u * 600 * 3);
  std::set<std::array<int, 3>> colours;
  for (uint32_t y = 0; y < png.height; ++y) {
    for (uint32_t x = 0; x < png.width; ++x) colours.insert(pixel(png, x, y));
  }
  EXPECT_GT(colours.size(), 2u);
  EXPECT_EQ(pixel(png, 0, 0), kWhitePx);
  for (int64_t i : {1, 50, 299}) {
    const auto [x, y] = unit_box_pixel(fr.position[2 * i], fr.position[2 * i + 1]);
    EXPECT_NE(pixel(png, x, y), kWhitePx) << i;
  }
  // The colour bar's top (below the text row) is viridis' yellow end.
  const auto top = pixel(png, 800 - 92 + 10, 40);
  EXPECT_GT(top[0], 200);
  EXPECT_GT(top[1], 200);
  EXPECT_LT(top[2], 90);

  // Deterministic.
  ASSERT_TRUE(render_png(fr, {0, 0, 0}, {1, 1, 0}, RenderOptions{}, path("b.png")).ok());
  EXPECT_EQ(read_file(path("b.png")), file);
}

// Black pixels (text) in the rectangle [x0, x1) x [y0, y1).
int black_pixels(const Png& png, int x0, int y0, int x1, int y1) {
  int n = 0;
  for (int y = y0; y < y1; ++y) {
    for (int x = x0; x < x1; ++x) n += pixel(png, x, y) == std::array<int, 3>{0, 0, 0};
  }
  return n;
}

TEST_F(OutputTest, PngLabelsTimeStepAndTheColourFieldWithItsUnit) {
  const DecodedFrame fr = make_frame(2, 300);
  RenderOptions o;
  o.color_field = "pressure";
  ASSERT_TRUE(render_png(fr, {0, 0, 0}, {1, 1, 0}, o, path("l.png")).ok());
  const Png png = decode_png(read_file(path("l.png")));
  // "t = 0.125 s   step 7" on the left of the text row, "pressure (Pa)" on the right; each
  // glyph pixel 2 x 2 at this size.
  EXPECT_GT(black_pixels(png, 12, 12, 300, 26), 100);
  EXPECT_GT(black_pixels(png, 800 - 12 - 160, 12, 800 - 12, 26), 100);
  EXPECT_EQ(black_pixels(png, 320, 12, 600, 26), 0);  // nothing in between
  // Five labelled ticks beside the bar: text at its middle too, not only at the ends.
  EXPECT_GT(black_pixels(png, 800 - 92 + 27, 300, 800, 320), 10);
  // The labels change with the field: speed (m/s) is shorter than pressure (Pa).
  o.color_field = "speed";
  ASSERT_TRUE(render_png(fr, {0, 0, 0}, {1, 1, 0}, o, path("s.png")).ok());
  const Png speed = decode_png(read_file(path("s.png")));
  EXPECT_NE(black_pixels(speed, 800 - 12 - 160, 12, 800 - 12, 26),
            black_pixels(png, 800 - 12 - 160, 12, 800 - 12, 26));
  // Without a colour field only the time and step.
  o.color_field = "none";
  ASSERT_TRUE(render_png(fr, {0, 0, 0}, {1, 1, 0}, o, path("n.png")).ok());
  const Png none = decode_png(read_file(path("n.png")));
  EXPECT_GT(black_pixels(none, 12, 12, 300, 26), 100);
  EXPECT_EQ(black_pixels(none, 800 - 12 - 160, 12, 800 - 12, 26), 0);
}

TEST_F(OutputTest, PngZeroFieldIsTheLowEndOfZeroToOne) {
  DecodedFrame fr = make_frame(2, 50);
  std::fill(fr.velocity.begin(), fr.velocity.end(), 0.0f);  // at rest: speed 0 everywhere
  RenderOptions o;
  o.point_size_px = 12;
  ASSERT_TRUE(render_png(fr, {0, 0, 0}, {1, 1, 0}, o, path("z.png")).ok());
  const Png png = decode_png(read_file(path("z.png")));
  const auto [x, y] = unit_box_pixel(fr.position[2 * 3], fr.position[2 * 3 + 1]);
  EXPECT_EQ(pixel(png, x, y), (std::array<int, 3>{68, 1, 84}));  // viridis(0), not the middle
}

// The pixels of the plot area (below the text row, left of the colour bar) that are coloured:
// not white, grey (the box) or black.
std::vector<std::pair<int, int>> coloured_pixels(const Png& png) {
  std::vector<std::pair<int, int>> out;
  for (uint32_t y = 32; y < png.height; ++y) {
    for (uint32_t x = 0; x < 800 - 92; ++x) {
      const auto p = pixel(png, x, y);
      if (p[0] != p[1] || p[1] != p[2]) out.push_back({static_cast<int>(x), static_cast<int>(y)});
    }
  }
  return out;
}

TEST_F(OutputTest, Png3DIsAShadedPerspectiveViewWithNearParticlesInFront) {
  // One particle of a unit box near the camera's side (+z), one far: in perspective the near one
  // looks larger; spheres are shaded (many tones of one colour).
  DecodedFrame one;
  one.dimension = 3;
  one.num_particles = 1;
  one.density = {1000};
  RenderOptions o;
  o.color_field = "density";
  o.lo = 990, o.hi = 1010;
  o.point_size_px = 60;
  const auto render = [&](const DecodedFrame& fr, const char* name) {
    EXPECT_TRUE(render_png(fr, {0, 0, 0}, {1, 1, 1}, o, path(name)).ok());
    return decode_png(read_file(path(name)));
  };
  one.position = {0.5f, 0.5f, 0.9f};
  const Png near = render(one, "near.png");
  one.position = {0.5f, 0.5f, 0.1f};
  const Png far = render(one, "far.png");
  const auto near_px = coloured_pixels(near), far_px = coloured_pixels(far);
  EXPECT_GT(near_px.size(), 1.5 * far_px.size());
  std::set<std::array<int, 3>> tones;
  for (const auto& [x, y] : near_px) tones.insert(pixel(near, x, y));
  EXPECT_GT(tones.size(), 30u);
  // Both, overlapping on the screen (z 0.55 and 0.45): the near one is drawn over the far one,
  // whichever value each has, so its centre shows its colour.
  DecodedFrame two;
  two.dimension = 3;
  two.num_particles = 2;
  two.position = {0.5f, 0.5f, 0.45f, 0.5f, 0.5f, 0.55f};
  one.position = {0.5f, 0.5f, 0.55f};
  const auto alone = coloured_pixels(render(one, "alone.png"));
  ASSERT_FALSE(alone.empty());
  double cx = 0, cy = 0;
  for (const auto& [x, y] : alone) cx += x, cy += y;
  cx /= alone.size(), cy /= alone.size();
  for (const float near_value : {1010.0f, 990.0f}) {
    two.density = {2000 - near_value, near_value};
    const Png both = render(two, "both.png");
    const auto p = pixel(both, static_cast<int>(cx), static_cast<int>(cy));
    // viridis' high end is yellow (red and green over blue), its low end purple (blue over green).
    if (near_value > 1000) {
      EXPECT_GT(p[1], p[2]) << p[0] << "," << p[1] << "," << p[2];
    } else {
      EXPECT_GT(p[2], p[1]) << p[0] << "," << p[1] << "," << p[2];
    }
  }
  // Deterministic.
  render(one, "again.png");
  EXPECT_EQ(read_file(path("again.png")), read_file(path("alone.png")));
}

TEST_F(OutputTest, PngLatticeOfSmallParticlesHasNoGaps) {
  // 200 x 200 particles on a lattice filling the unit box: under 3 px apart, drawn as touching
  // squares, so no background shows between them (discs left a moire of white specks).
  DecodedFrame fr;
  fr.dimension = 2;
  fr.num_particles = 200 * 200;
  for (int j = 0; j < 200; ++j) {
    for (int i = 0; i < 200; ++i) {
      fr.position.push_back(static_cast<float>((i + 0.5) / 200));
      fr.position.push_back(static_cast<float>((j + 0.5) / 200));
      fr.velocity.push_back(1);
      fr.velocity.push_back(0);
    }
  }
  ASSERT_TRUE(render_png(fr, {0, 0, 0}, {1, 1, 0}, RenderOptions{}, path("g.png")).ok());
  const Png png = decode_png(read_file(path("g.png")));
  int white = 0;
  for (int y = 40; y < 580; ++y) {
    for (int x = 84; x < 624; ++x) white += pixel(png, x, y) == kWhitePx;
  }
  EXPECT_EQ(white, 0);
}

TEST_F(OutputTest, PngNearParticlesCoverFarOnes) {
  // Two particles on the same line of sight: the near one (value hi -> yellow) must show.
  DecodedFrame fr;
  fr.dimension = 3;
  fr.num_particles = 2;
  fr.position = {0.25f, 0.5f, 0.9f, 0.25f, 0.5f, 0.1f};
  fr.density = {1000, 1010};
  RenderOptions o;
  o.color_field = "density";
  o.point_size_px = 30;
  o.perspective = false;  // the flat projections along an axis
  const std::array<double, 3> lo{0, 0, 0}, hi{1, 1, 1};
  // Seen from +z the particle at z = 0.9 is near; from -y both are seen side by side.
  ASSERT_TRUE(render_png(fr, lo, hi, o, path("z.png")).ok());
  Png png = decode_png(read_file(path("z.png")));
  auto [x, y] = unit_box_pixel(0.25, 0.5);
  EXPECT_EQ(pixel(png, x, y), (std::array<int, 3>{68, 1, 84}));  // density 1000 = lo
  std::swap(fr.density[0], fr.density[1]);
  ASSERT_TRUE(render_png(fr, lo, hi, o, path("z.png")).ok());
  png = decode_png(read_file(path("z.png")));
  EXPECT_EQ(pixel(png, x, y), (std::array<int, 3>{253, 231, 37}));  // 1010 = hi

  o.view_axis = 1;  // x right, z up
  ASSERT_TRUE(render_png(fr, lo, hi, o, path("y.png")).ok());
  png = decode_png(read_file(path("y.png")));
  std::tie(x, y) = unit_box_pixel(0.25, 0.9);
  EXPECT_EQ(pixel(png, x, y), (std::array<int, 3>{253, 231, 37}));
  std::tie(x, y) = unit_box_pixel(0.25, 0.1);
  EXPECT_EQ(pixel(png, x, y), (std::array<int, 3>{68, 1, 84}));

  o.view_axis = 0;  // y right, z up
  ASSERT_TRUE(render_png(fr, lo, hi, o, path("x.png")).ok());
  png = decode_png(read_file(path("x.png")));
  std::tie(x, y) = unit_box_pixel(0.5, 0.9);
  EXPECT_NE(pixel(png, x, y), kWhitePx);
}

TEST_F(OutputTest, PngOptions) {
  const DecodedFrame fr = make_frame(3, 500);
  RenderOptions o;
  o.width = 320;
  o.height = 240;
  for (const char* field :
       {"speed", "density", "pressure", "vx", "vy", "vz", "kind", "id", "none"}) {
    o.color_field = field;
    ASSERT_TRUE(render_png(fr, {0, 0, 0}, {1, 1, 1}, o, path("o.png")).ok()) << field;
    const Png png = decode_png(read_file(path("o.png")));
    EXPECT_EQ(png.width, 320u);
    EXPECT_EQ(png.height, 240u);
  }
  // A degenerate domain falls back to the particles' bounding box; a fixed range is allowed.
  o.color_field = "pressure";
  o.lo = -1;
  o.hi = 1;
  EXPECT_TRUE(render_png(fr, {0, 0, 0}, {0, 0, 0}, o, path("o.png")).ok());
  o.hi = NAN;
  EXPECT_TRUE(render_png(fr, {0, 0, 0}, {1, 1, 1}, o, path("o.png")).ok());
  o.width = 32;
  o.height = 32;
  EXPECT_TRUE(render_png(fr, {0, 0, 0}, {1, 1, 1}, o, path("o.png")).ok());
  EXPECT_EQ(decode_png(read_file(path("o.png"))).width, 32u);
  EXPECT_TRUE(render_png(make_frame(2, 0), {0, 0, 0}, {1, 1, 1}, o, path("o.png")).ok());
}

TEST_F(OutputTest, PngErrors) {
  const std::array<double, 3> lo{0, 0, 0}, hi{1, 1, 1};
  DecodedFrame no_vel = make_frame(2, 10, Fields{true, false, true, true, true, true});
  absl::Status st = render_png(no_vel, lo, hi, RenderOptions{}, path("e.png"));
  EXPECT_EQ(st.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(st.message().find("\"speed\" needs velocity"), std::string::npos) << st;

  RenderOptions o;
  o.color_field = "pressure";
  DecodedFrame no_p = make_frame(3, 10, Fields{true, true, true, false, true, true});
  st = render_png(no_p, lo, hi, o, path("e.png"));
  EXPECT_EQ(st.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(st.message().find("pressure"), std::string::npos) << st;

  o.color_field = "vz";
  EXPECT_EQ(render_png(make_frame(2, 10), lo, hi, o, path("e.png")).code(),
            absl::StatusCode::kInvalidArgument);
  o.color_field = "temperature";
  st = render_png(make_frame(2, 10), lo, hi, o, path("e.png"));
  EXPECT_EQ(st.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(st.message().find("temperature"), std::string::npos) << st;

  const auto bad = [&](auto edit) {
    RenderOptions b;
    edit(b);
    return render_png(make_frame(3, 10), lo, hi, b, path("e.png")).code();
  };
  EXPECT_EQ(bad([](RenderOptions& b) { b.width = 0; }), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(bad([](RenderOptions& b) { b.height = 100000; }), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(bad([](RenderOptions& b) { b.view_axis = 3; }), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(bad([](RenderOptions& b) { b.point_size_px = -1; }),
            absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(bad([](RenderOptions& b) { b.lo = 2, b.hi = 1; }), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(render_png(make_frame(3, 10, Fields{false, true, true, true, true, true}), lo, hi,
                       RenderOptions{}, path("e.png"))
                .code(),
            absl::StatusCode::kInvalidArgument);
  EXPECT_TRUE(listing().empty());
}

}  // namespace
}  // namespace sph::client
