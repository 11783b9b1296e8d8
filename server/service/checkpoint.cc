#include "server/service/checkpoint.h"

#include <zlib.h>

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstring>
#include <set>

#include "absl/strings/str_format.h"
#include "absl/strings/str_join.h"
#include "google/protobuf/util/time_util.h"
#include "server/convert/convert.h"
#include "server/engine/bodies.h"
#include "server/engine/check.h"

namespace sph::service {
namespace {

static_assert(std::endian::native == std::endian::little,
              "the checkpoint format is little-endian; this writer copies arrays as they are");

absl::Status bad(const std::string& what) {
  return absl::InvalidArgumentError("checkpoint: " + what);
}

uint32_t crc32_update(uint32_t crc, const void* data, size_t n) {
  return static_cast<uint32_t>(crc32_z(crc, static_cast<const Bytef*>(data), n));
}
uint32_t crc32_of(std::string_view b) {
  return crc32_update(static_cast<uint32_t>(crc32_z(0, nullptr, 0)), b.data(), b.size());
}

uint64_t align8(uint64_t n) { return (n + 7) & ~uint64_t{7}; }


template <class T>
std::string_view bytes_of(const std::vector<T>& v) {
  return {reinterpret_cast<const char*>(v.data()), v.size() * sizeof(T)};
}

uint32_t get_u32(const char* p) {
  uint32_t v;
  std::memcpy(&v, p, sizeof v);
  return v;
}
uint64_t get_u64(const char* p) {
  uint64_t v;
  std::memcpy(&v, p, sizeof v);
  return v;
}
void put(std::string* out, const void* p, size_t n) { out->append(static_cast<const char*>(p), n); }

bool all_zero(std::string_view b) {
  return std::all_of(b.begin(), b.end(), [](char c) { return c == 0; });
}

}  // namespace

size_t section_dtype_bytes(const std::string& dtype) {
  if (dtype == "f64" || dtype == "i64") return 8;
  if (dtype == "u32") return 4;
  return 0;
}

std::string assemble_checkpoint(v1::CheckpointHeader header,
                                const std::vector<SectionBytes>& sections) {
  header.clear_sections();
  uint64_t offset = 0, end = 0;
  for (const SectionBytes& s : sections) {
    const size_t value_bytes = section_dtype_bytes(s.dtype);
    const uint64_t length = static_cast<uint64_t>(s.rows) * s.components * value_bytes;
    SPH_CHECK(value_bytes != 0 && s.bytes.size() == length, "assemble_checkpoint: section ", s.name,
              ": ", s.bytes.size(), " bytes for ", s.rows, " x ", s.components, " ", s.dtype);
    v1::CheckpointSection* info = header.add_sections();
    info->set_name(s.name);
    info->set_dtype(s.dtype);
    info->set_components(s.components);
    info->set_rows(s.rows);
    info->set_offset(static_cast<int64_t>(offset));
    info->set_length(static_cast<int64_t>(length));
    info->set_crc32(crc32_of(s.bytes));
    end = offset + length;
    offset = align8(end);
  }
  header.set_data_bytes(static_cast<int64_t>(end));
  const std::string h = header.SerializeAsString();
  const uint64_t data_start = align8(kCheckpointPreambleBytes + h.size());
  std::string out;
  out.reserve(data_start + end);
  put(&out, kCheckpointMagic, sizeof kCheckpointMagic);
  const uint32_t version = kCheckpointFormatVersion, crc = crc32_of(h);
  const uint64_t h_size = h.size();
  put(&out, &version, sizeof version);
  put(&out, &crc, sizeof crc);
  put(&out, &h_size, sizeof h_size);
  out += h;
  for (size_t i = 0; i < sections.size(); ++i) {
    out.resize(data_start + static_cast<uint64_t>(header.sections(static_cast<int>(i)).offset()),
               '\0');
    out.append(sections[i].bytes);
  }
  out.resize(data_start + end, '\0');
  return out;
}

absl::StatusOr<std::optional<CheckpointHeaderInfo>> read_checkpoint_header(std::string_view b) {
  const size_t magic = std::min(b.size(), sizeof kCheckpointMagic);
  if (std::memcmp(b.data(), kCheckpointMagic, magic) != 0) {
    return bad("not a sphd checkpoint: it does not start with the magic \"SPHCKPT\\0\"");
  }
  if (b.size() < kCheckpointPreambleBytes) return std::nullopt;
  const uint32_t version = get_u32(b.data() + 8);
  if (version != kCheckpointFormatVersion) {
    return bad(absl::StrFormat(
        "format version %d; this server reads version %d%s", version, kCheckpointFormatVersion,
        version > kCheckpointFormatVersion ? " (written by a newer sphd?)" : ""));
  }
  const uint32_t crc = get_u32(b.data() + 12);
  const uint64_t h_size = get_u64(b.data() + 16);
  if (h_size > kMaxCheckpointHeaderBytes) {
    return bad(
        absl::StrFormat("the preamble gives a header of %d bytes, over the %d-byte limit "
                        "(a corrupt preamble)",
                        h_size, kMaxCheckpointHeaderBytes));
  }
  if (b.size() < kCheckpointPreambleBytes + h_size) return std::nullopt;
  const std::string_view h = b.substr(kCheckpointPreambleBytes, h_size);
  if (const uint32_t got = crc32_of(h); got != crc) {
    return bad(
        absl::StrFormat("the header (bytes 24 to %d) is corrupt: its CRC-32 is 0x%08x, "
                        "the preamble says 0x%08x",
                        kCheckpointPreambleBytes + h_size, got, crc));
  }
  CheckpointHeaderInfo info;
  if (!info.header.ParseFromArray(h.data(), static_cast<int>(h.size()))) {
    return bad("the header does not parse as a sph.v1.CheckpointHeader");
  }
  info.file_bytes = align8(kCheckpointPreambleBytes + h_size) +
                    static_cast<uint64_t>(std::max<int64_t>(0, info.header.data_bytes()));
  return info;
}

absl::StatusOr<CheckpointFile> read_checkpoint_file(std::string_view b) {
  absl::StatusOr<std::optional<CheckpointHeaderInfo>> h = read_checkpoint_header(b);
  if (!h.ok()) return h.status();
  if (!*h) {
    if (b.size() < kCheckpointPreambleBytes) {
      return bad(absl::StrFormat("truncated: %d bytes, shorter than the %d-byte preamble", b.size(),
                                 kCheckpointPreambleBytes));
    }
    return bad(absl::StrFormat("truncated: %d bytes, the preamble and header need %d", b.size(),
                               kCheckpointPreambleBytes + get_u64(b.data() + 16)));
  }
  CheckpointFile f;
  f.header = std::move((*h)->header);
  f.file_bytes = b.size();
  const v1::CheckpointHeader& header = f.header;
  const uint64_t h_end = kCheckpointPreambleBytes + get_u64(b.data() + 16);
  const uint64_t data_start = align8(h_end);
  if (header.data_bytes() < 0) {
    return bad(absl::StrFormat("data_bytes: must be >= 0, got %d", header.data_bytes()));
  }
  const uint64_t data_bytes = static_cast<uint64_t>(header.data_bytes());
  const uint64_t want = data_start + data_bytes;
  if (b.size() < want) {
    return bad(absl::StrFormat("truncated: %d bytes of the %d its header announces (%d missing)",
                               b.size(), want, want - b.size()));
  }
  if (b.size() > want) {
    return bad(absl::StrFormat("%d bytes past the end its header announces (%d bytes)",
                               b.size() - want, want));
  }
  if (!all_zero(b.substr(h_end, data_start - h_end))) {
    return bad("the padding after the header is not zero");
  }
  const std::string_view data = b.substr(data_start);
  uint64_t end = 0;
  for (int i = 0; i < header.sections_size(); ++i) {
    const v1::CheckpointSection& s = header.sections(i);
    const std::string what = absl::StrFormat("section %d (\"%s\")", i, s.name());
    if (s.name().empty()) return bad(absl::StrFormat("section %d: no name", i));
    if (f.sections.count(s.name())) return bad(what + ": given twice");
    const size_t size = section_dtype_bytes(s.dtype());
    if (size == 0) {
      return bad(absl::StrFormat("%s: unknown dtype \"%s\" (f64, i64, u32)", what, s.dtype()));
    }
    if (s.components() < 1 || s.rows() < 0 || static_cast<uint64_t>(s.rows()) > data_bytes / size) {
      return bad(absl::StrFormat("%s: %d rows of %d components do not fit the file", what, s.rows(),
                                 s.components()));
    }
    const uint64_t length = static_cast<uint64_t>(s.rows()) * s.components() * size;
    if (s.length() < 0 || static_cast<uint64_t>(s.length()) != length) {
      return bad(absl::StrFormat("%s: length %d bytes, its %d rows of %d %s need %d", what,
                                 s.length(), s.rows(), s.components(), s.dtype(), length));
    }
    if (s.offset() < 0 || s.offset() % 8 != 0 || static_cast<uint64_t>(s.offset()) < end ||
        static_cast<uint64_t>(s.offset()) > data_bytes ||
        length > data_bytes - static_cast<uint64_t>(s.offset())) {
      return bad(
          absl::StrFormat("%s: offset %d is not a multiple of 8 after the previous "
                          "section (which ends at %d) with the section inside the data "
                          "area (%d bytes)",
                          what, s.offset(), end, data_bytes));
    }
    const uint64_t offset = static_cast<uint64_t>(s.offset());
    if (!all_zero(data.substr(end, offset - end))) {
      return bad(what + ": the padding before it is not zero");
    }
    const std::string_view bytes = data.substr(offset, length);
    if (const uint32_t got = crc32_of(bytes); got != s.crc32()) {
      return bad(
          absl::StrFormat("%s (bytes %d to %d of the file) is corrupt: its CRC-32 is "
                          "0x%08x, the header says 0x%08x",
                          what, data_start + offset, data_start + offset + length, got, s.crc32()));
    }
    f.sections[s.name()] = bytes;
    end = offset + length;
  }
  if (end != data_bytes) {
    return bad(
        absl::StrFormat("the data area is %d bytes, its sections end at %d", data_bytes, end));
  }
  return f;
}

template <int Dim>
uint32_t model_crc32(const Model<Dim>& m) {
  uint32_t c = static_cast<uint32_t>(crc32_z(0, nullptr, 0));
  const int64_t counts[] = {Dim, static_cast<int64_t>(m.num_fluid()),
                            static_cast<int64_t>(m.num_solid())};
  const Real constants[] = {m.h, m.c0, m.dt_initial, m.dt_floor, m.rho0};
  c = crc32_update(c, counts, sizeof counts);
  c = crc32_update(c, constants, sizeof constants);
  for (std::string_view b : {bytes_of(m.x0), bytes_of(m.v0), bytes_of(m.m0), bytes_of(m.rho_init),
                             bytes_of(m.solids.x), bytes_of(m.solids.psi)}) {
    c = crc32_update(c, b.data(), b.size());
  }
  // Bodies' samples (a scene without bodies keeps the CRC it had before them).
  for (std::string_view b : {bytes_of(m.body_particles.local), bytes_of(m.body_particles.psi)}) {
    if (!b.empty()) c = crc32_update(c, b.data(), b.size());
  }
  return c;
}

template <int Dim>
std::string write_checkpoint(const CheckpointSource<Dim>& src) {
  static_assert(sizeof(Vec<Dim>) == Dim * sizeof(Real), "vectors must be packed doubles");
  const Model<Dim>& m = *src.model;
  const State<Dim>& s = *src.state;
  const size_t n = s.num_fluid();
  v1::CheckpointHeader h;
  h.set_server_version(src.server_version);
  h.set_session(src.session);
  *h.mutable_create_time() = google::protobuf::util::TimeUtil::GetCurrentTime();
  *h.mutable_scene() = *src.scene;
  h.set_dimension(Dim);
  h.set_num_fluid(static_cast<int64_t>(m.num_fluid()));
  h.set_num_solid(static_cast<int64_t>(m.num_solid()));
  h.set_model_crc32(model_crc32(m));
  h.set_step(s.step);
  h.set_time(s.time);
  h.set_rho_dt(s.pending_rho_dt);
  h.set_diverged(s.diverged());
  if (s.diverged()) *h.mutable_diagnosis() = convert::to_proto(s.diagnosis);
  *h.mutable_diagnostics() = convert::to_proto(s.last);
  h.set_has_pressure(s.p.size() == n && n > 0);
  h.set_total_wall_seconds(src.total_wall_seconds);
  h.set_session_parent(src.session_parent);
  h.set_session_parent_step(src.session_parent_step);
  if (src.session_create_unix_nanos != 0) {
    *h.mutable_session_create_time() =
        google::protobuf::util::TimeUtil::NanosecondsToTimestamp(src.session_create_unix_nanos);
  }

  std::vector<SectionBytes> sections = {
      {"position", "f64", Dim, static_cast<int64_t>(n), bytes_of(s.x)},
      {"velocity", "f64", Dim, static_cast<int64_t>(n), bytes_of(s.v)},
      {"id", "u32", 1, static_cast<int64_t>(n), bytes_of(s.id)},
  };
  if (s.rho.size() == n && n > 0) {
    sections.push_back({"density", "f64", 1, static_cast<int64_t>(n), bytes_of(s.rho)});
  }
  const std::vector<Real> bodies = pack_body_states<Dim>(s.bodies);
  if (!m.bodies.empty()) {
    sections.push_back({"body_state", "f64", body_state_components<Dim>(),
                        static_cast<int64_t>(m.bodies.size()), bytes_of(bodies)});
    h.set_body_wall_contacts(s.body_wall_contacts);
  }
  ProbeLog::Samples samples;
  if (src.probes) {
    samples = src.probes->kept_samples();
    for (const std::string& name : src.probes->names()) h.add_probe_names(name);
    h.set_probe_samples_total(samples.total);
    h.set_probe_frame_cursor(src.probe_frame_cursor);
    const int64_t kept = static_cast<int64_t>(samples.steps.size());
    sections.push_back({"probe_step", "i64", 1, kept, bytes_of(samples.steps)});
    sections.push_back({"probe_time", "f64", 1, kept, bytes_of(samples.times)});
    sections.push_back({"probe_value", "f64", static_cast<int>(src.probes->num_probes()), kept,
                        bytes_of(samples.values)});
  }
  return assemble_checkpoint(std::move(h), sections);
}

template <int Dim>
absl::StatusOr<RestoredRun<Dim>> restore_run(const Model<Dim>& m, const CheckpointFile& file) {
  const v1::CheckpointHeader& h = file.header;
  const uint32_t crc = model_crc32(m);
  if (h.dimension() != Dim || h.num_fluid() != static_cast<int64_t>(m.num_fluid()) ||
      h.num_solid() != static_cast<int64_t>(m.num_solid()) || h.model_crc32() != crc) {
    return bad(absl::StrFormat(
        "it was taken from a %dD model of %d fluid + %d solid particles (model CRC-32 0x%08x, "
        "written by sphd %s); this server compiles its scene to a %dD model of %d + %d (0x%08x), "
        "so it cannot continue that run",
        h.dimension(), h.num_fluid(), h.num_solid(), h.model_crc32(), h.server_version(), Dim,
        m.num_fluid(), m.num_solid(), crc));
  }
  // The particles the run still has: the model's, fewer when open faces removed some (the
  // engine checks the rest when it completes the state).
  int64_t n = static_cast<int64_t>(m.num_fluid());
  if (m.terms.open_faces) {
    for (const v1::CheckpointSection& sec : h.sections()) {
      if (sec.name() == "position" && sec.rows() >= 0) n = std::min(n, sec.rows());
    }
  }
  const size_t k = m.probes.size();
  std::set<std::string> known = {"position", "velocity", "id", "density"};
  if (!m.probes.empty()) known.insert({"probe_step", "probe_time", "probe_value"});
  if (!m.bodies.empty()) known.insert("body_state");
  for (const auto& [name, bytes] : file.sections) {
    if (!known.count(name)) {
      return bad(
          absl::StrFormat("section \"%s\" does not belong in a checkpoint of format "
                          "version %d of this scene",
                          name, kCheckpointFormatVersion));
    }
  }
  // The section `name`, checked to be `dtype` x `components` x `rows` (rows < 0: any).
  const auto section = [&](const std::string& name, const char* dtype, int components,
                           int64_t rows) -> absl::StatusOr<const v1::CheckpointSection*> {
    for (const v1::CheckpointSection& s : h.sections()) {
      if (s.name() != name) continue;
      if (s.dtype() != dtype || s.components() != components || (rows >= 0 && s.rows() != rows)) {
        return bad(absl::StrFormat("section \"%s\" is %d x %d %s, expected %d x %d %s", name,
                                   s.rows(), s.components(), s.dtype(), rows, components, dtype));
      }
      return &s;
    }
    return nullptr;
  };
  const auto copy_into = [&](const std::string& name, auto* out) {
    const std::string_view b = file.sections.at(name);
    out->resize(b.size() / sizeof((*out)[0]));
    // A run whose open faces let every fluid particle out has empty sections; memcpy must not
    // see the null data() of an empty vector.
    if (!b.empty()) std::memcpy(static_cast<void*>(out->data()), b.data(), b.size());
  };

  RestoredRun<Dim> r;
  State<Dim>& s = r.state;
  for (const char* name : {"position", "velocity", "id"}) {
    const bool vec = std::strcmp(name, "id") != 0;
    auto sec = section(name, vec ? "f64" : "u32", vec ? Dim : 1, n);
    if (!sec.ok()) return sec.status();
    if (!*sec) return bad(absl::StrFormat("section \"%s\" is missing", name));
  }
  copy_into("position", &s.x);
  copy_into("velocity", &s.v);
  copy_into("id", &s.id);
  auto rho = section("density", "f64", 1, n);
  if (!rho.ok()) return rho.status();
  if (*rho) copy_into("density", &s.rho);
  s.step = h.step();
  s.time = h.time();
  s.pending_rho_dt = h.rho_dt();
  if (absl::Status st = convert::from_proto(h.diagnostics(), &s.last); !st.ok()) {
    return bad(std::string(st.message()));
  }
  // The contact count is state proper that the last diagnostics carry.
  if (s.last.wall_contacts < 0) {
    return bad(
        absl::StrFormat("diagnostics.wall_contacts: must be >= 0, got %d", s.last.wall_contacts));
  }
  s.wall_contacts = s.last.wall_contacts;
  if (!m.bodies.empty()) {
    auto sec = section("body_state", "f64", body_state_components<Dim>(),
                       static_cast<int64_t>(m.bodies.size()));
    if (!sec.ok()) return sec.status();
    if (!*sec) return bad("section \"body_state\" is missing");
    std::vector<Real> values;
    copy_into("body_state", &values);
    if (absl::Status st = unpack_body_states(m, values, &s.bodies); !st.ok()) {
      return bad(std::string(st.message()));
    }
    if (h.body_wall_contacts() < 0) {
      return bad(
          absl::StrFormat("body_wall_contacts: must be >= 0, got %d", h.body_wall_contacts()));
    }
    s.body_wall_contacts = h.body_wall_contacts();
  } else if (h.body_wall_contacts() != 0) {
    return bad("body_wall_contacts for a scene without bodies");
  }
  if (h.diverged()) {
    if (absl::Status st = convert::from_proto(h.diagnosis(), &s.diagnosis); !st.ok()) {
      return bad(std::string(st.message()));
    }
    if (s.diagnosis.check == DivergenceCheck::kNone) {
      return bad(absl::StrFormat("diagnosis.check: %d is not a divergence check of a diverged "
                                 "session",
                                 static_cast<int>(h.diagnosis().check())));
    }
    s.status = RunStatus::kDiverged;
  }
  if (absl::Status st = complete_restored_state(m, h.has_pressure(), &s); !st.ok()) {
    return bad(std::string(st.message()));
  }

  // Probes: the scene's names, and the kept samples.
  const std::vector<std::string> names(h.probe_names().begin(), h.probe_names().end());
  if (names != m.probes.names) {
    return bad(absl::StrFormat("probe_names: [%s], the scene's probes are [%s]",
                               absl::StrJoin(names, ", "), absl::StrJoin(m.probes.names, ", ")));
  }
  if (!m.probes.empty()) {
    auto steps = section("probe_step", "i64", 1, -1);
    if (!steps.ok()) return steps.status();
    if (!*steps) return bad("section \"probe_step\" is missing");
    const int64_t rows = (*steps)->rows();
    auto times = section("probe_time", "f64", 1, rows);
    if (!times.ok()) return times.status();
    auto values = section("probe_value", "f64", static_cast<int>(k), rows);
    if (!values.ok()) return values.status();
    if (!*times || !*values) return bad("the probe_time or probe_value section is missing");
    if (h.probe_samples_total() < rows) {
      return bad(absl::StrFormat("probe_samples_total: %d, fewer than the %d samples kept",
                                 h.probe_samples_total(), rows));
    }
    if (h.probe_frame_cursor() < 0 || h.probe_frame_cursor() > h.probe_samples_total()) {
      return bad(absl::StrFormat("probe_frame_cursor: %d, not in [0, probe_samples_total = %d]",
                                 h.probe_frame_cursor(), h.probe_samples_total()));
    }
    r.probes.total = h.probe_samples_total();
    copy_into("probe_step", &r.probes.steps);
    copy_into("probe_time", &r.probes.times);
    copy_into("probe_value", &r.probes.values);
    r.probe_frame_cursor = h.probe_frame_cursor();
  } else if (h.probe_samples_total() != 0 || h.probe_frame_cursor() != 0) {
    return bad("probe samples for a scene without probes");
  }
  if (!(h.total_wall_seconds() >= 0) || !std::isfinite(h.total_wall_seconds())) {
    return bad(absl::StrFormat("total_wall_seconds: must be finite and >= 0, got %g",
                               h.total_wall_seconds()));
  }
  r.total_wall_seconds = h.total_wall_seconds();
  r.parent = h.session();
  r.parent_step = h.step();
  return r;
}

#define SPH_INSTANTIATE(D)                                              \
  template uint32_t model_crc32<D>(const Model<D>&);                    \
  template std::string write_checkpoint<D>(const CheckpointSource<D>&); \
  template absl::StatusOr<RestoredRun<D>> restore_run<D>(const Model<D>&, const CheckpointFile&);
SPH_INSTANTIATE(2)
SPH_INSTANTIATE(3)
#undef SPH_INSTANTIATE

}  // namespace sph::service
