// sphctl: the scripting CLI of sphd.
//
//   sphctl [--server HOST:PORT] [--token T | --token-file F] [--tls-ca PEM] [--timeout S]
//          [--json] [-q] COMMAND [flags] [args]
//
// Results go to stdout (one JSON object per line with --json), diagnostics and progress to
// stderr. Exit codes are in cli.h and `sphctl --help`.
#include <unistd.h>

#include <algorithm>
#include <cctype>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <deque>
#include <filesystem>
#include <fstream>
#include <functional>
#include <iostream>
#include <mutex>
#include <optional>
#include <random>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_join.h"
#include "absl/strings/str_replace.h"
#include "absl/strings/str_split.h"
#include "absl/strings/string_view.h"
#include "client/cli.h"
#include "client/frame_decoder.h"
#include "client/json_text.h"
#include "client/output/frame_writers.h"
#include "client/output/png_render.h"
#include "client/output/surface_writers.h"
#include "client/probe_samples.h"
#include "client/surface_output.h"
#include "client/view/view_frame.h"
#include "client/view/view_server.h"
#include "google/protobuf/struct.pb.h"
#include "google/protobuf/util/json_util.h"
#include "grpc/health/v1/health.grpc.pb.h"

namespace sph::cli {
namespace {

constexpr const char* kVersion = "0.1.0";

// One flag of a command, for its parser and its --help.
struct FlagDoc {
  absl::string_view name;   // "--until"
  absl::string_view value;  // "S"; empty for a switch
  absl::string_view doc;    // one line
};

// One command: its arguments, what it does, its flags and an example. The global help and each
// command's --help are made from these.
struct CommandDoc {
  absl::string_view name;
  absl::string_view args;     // after the name: "NAME (--steps N | --until S)"
  absl::string_view summary;  // lines of at most 70 characters
  std::vector<FlagDoc> flags;
  absl::string_view example;
};

std::vector<FlagDoc> frame_flags(absl::string_view fields_doc, bool single_file) {
  std::vector<FlagDoc> f = {
      {"--fields", "F", fields_doc},
      {"--format", "FMT",
       "vtp (ParaView, with a .pvd time series), ply (Blender), csv, raw (stdout), png, obj "
       "(surfaces)"},
      {"--out", "PATH",
       single_file ? "the file (the format from its extension); with --format raw, - = stdout"
                   : "folder for the frames (default frames)"},
      {"--encoding", "E", "on the wire: f32 (default), f16, q16 (positions quantised to 16 bits)"},
      {"--solids", "", "include the solid boundary particles"},
      {"--color-by", "F", "png: speed (default), density, pressure, vx, vy, vz, kind, id, none"},
      {"--range", "LO:HI", "png: fixed colour range in the field's unit (default: the frame's)"},
      {"--size", "WxH", "png: image size (default 800x600)"},
      {"--surface", "", "also the fluid's surface, made by sphd: surface_NNNNNN.vtp|ply|obj"},
      {"--surface-only", "", "the surface without the particles (--format obj implies it)"},
      {"--surface-params", "LIST",
       "voxel=F,radius=F,closing=F,smoothing=N,adaptivity=F (docs/surfaces.md)"},
  };
  return f;
}

std::vector<FlagDoc> join(std::vector<FlagDoc> a, const std::vector<FlagDoc>& b) {
  a.insert(a.end(), b.begin(), b.end());
  return a;
}

constexpr absl::string_view kFieldsDoc =
    "comma-separated: position,velocity,density,pressure,kind,id (default position)";
constexpr absl::string_view kRunFieldsDoc =
    "comma-separated fields (default position,velocity,density,pressure)";
const FlagDoc kLatestFlag = {
    "--latest", "", "latest-only delivery (a slow writer skips frames instead of slowing the run)"};

const FlagDoc kResumeFlag = {
    "--resume", "",
    "if the server goes away, wait for it and go on from the session's last checkpoint"};
const FlagDoc kResumeTimeoutFlag = {"--resume-timeout", "S",
                                    "with --resume: wait at most S seconds (default 300)"};

const std::vector<CommandDoc>& commands() {
  static const std::vector<CommandDoc> kCommands = {
      {"health", "", "is the server serving? (exit 0 yes, 6 no)", {}, "sphctl health"},
      {"info",
       "",
       "server version, sessions, limits, auth; the scene choices and options",
       {},
       "sphctl --json info"},
      {"create",
       "SCENE.json",
       "create a session from a scene file; prints its name",
       {},
       "sphctl create scenes/dam_break_2d.json"},
      {"list", "", "the open sessions", {}, "sphctl --json list"},
      {"get",
       "NAME",
       "one session: state, compiled facts, diagnostics",
       {},
       "sphctl get sessions/abc"},
      {"step",
       "NAME (--steps N | --until S)",
       "advance a session; prints the diagnostics",
       {{"--steps", "N", "take N steps"}, {"--until", "S", "step to simulated time S, seconds"}},
       "sphctl step sessions/abc --until 0.1"},
      {"stream", "NAME (--every S | --every-steps N) (--until S | --frames N) [frame flags]",
       "advance a session and write frames as it goes",
       join({{"--every", "S", "a frame every S seconds of simulated time"},
             {"--every-steps", "N", "a frame every N steps"},
             {"--until", "S", "stop at simulated time S, seconds"},
             {"--frames", "N", "stop after N frames"},
             {"--watch", "", "watch frames another client produces instead of advancing"},
             kLatestFlag,
             kResumeFlag,
             kResumeTimeoutFlag},
            frame_flags(kFieldsDoc, false)),
       "sphctl stream sessions/abc --every 0.05 --until 1 --fields position,pressure --out frames"},
      {"snapshot", "NAME [--fields F] [--format FMT] [--out FILE]",
       "write the current state as one frame", frame_flags(kFieldsDoc, true),
       "sphctl snapshot sessions/abc --fields position,pressure --out now.vtp"},
      {"probes",
       "NAME [--since N] [--csv FILE]",
       "the session's probe samples (Scene.probes) from sample N on, as\n"
       "a table, or as CSV (columns step,time,<probe names>) in FILE",
       {{"--since", "N", "from sample N on (default 0)"},
        {"--csv", "FILE", "write CSV to FILE instead of a table on stdout"}},
       "sphctl probes sessions/abc --csv probes.csv"},
      {"reset", "NAME", "back to t = 0", {}, "sphctl reset sessions/abc"},
      {"delete", "NAME", "delete a session", {}, "sphctl delete sessions/abc"},
      {"checkpoint",
       "NAME FILE",
       "save the session's complete state to FILE (- = stdout)",
       {},
       "sphctl checkpoint sessions/abc run.ckpt"},
      {"restore",
       "FILE [NEWNAME]",
       "create a session that continues the checkpoint FILE (- = stdin),\n"
       "named NEWNAME (sessions/ID or ID; default: the server picks);\n"
       "prints its name",
       {},
       "sphctl restore run.ckpt sessions/abc"},
      {"save",
       "NAME",
       "write the session to the server's state directory now (sphd\n"
       "--state_dir) and wait until it is on disk; prints the step and\n"
       "the file (exit 1 when the server keeps no state directory)",
       {},
       "sphctl save sessions/abc"},
      {"fork",
       "NAME [NEWNAME]",
       "create a session with a copy of NAME's complete state (a branch\n"
       "of the run); prints its name",
       {},
       "sphctl fork sessions/abc what-if"},
      {"run", "SCENE.json --until S (--every S | --every-steps N) [frame flags] [--probes FILE]",
       "create, stream to files, delete: a scene file to a folder of\n"
       "frames (position, velocity, density, pressure unless --fields);\n"
       "--probes writes every probe sample to FILE as CSV; Ctrl-C deletes\n"
       "the session too (unless --keep) and exits 130",
       join({{"--until", "S", "simulated end time, seconds"},
             {"--every", "S", "a frame every S seconds of simulated time"},
             {"--every-steps", "N", "a frame every N steps"},
             {"--frames", "N", "stop after N frames"},
             kLatestFlag,
             {"--probes", "FILE", "write every probe sample to FILE as CSV"},
             {"--keep", "", "keep the session (and print its name) instead of deleting it"},
             kResumeFlag,
             kResumeTimeoutFlag},
            frame_flags(kRunFieldsDoc, false)),
       "sphctl run scenes/dam_break_2d.json --until 1 --every 0.05 --out frames"},
      {"view",
       "(NAME | SCENE.json) [--port P] [--color-by F] [--range LO:HI] [flags]",
       "watch a session live in a web browser: serves a page (WebGL,\n"
       "2D and 3D) on 127.0.0.1 and prints its URL; with SCENE.json\n"
       "creates a session, steps it while the page plays, and deletes it\n"
       "on Ctrl-C (unless --keep); with NAME watches a session (--play:\n"
       "steps it too); latest-only, so a slow browser never slows the run",
       {{"--port", "P", "port of the page (default 8080; 0 = any free port)"},
        {"--bind", "ADDR",
         "address to listen on (default 127.0.0.1, this machine only; any\n"
         "other address requires the random access token in the printed URL)"},
        {"--fields", "F", "fields fetched (default position,velocity,density,pressure)"},
        {"--color-by", "F",
         "speed (default), vx, vy, vz, density, pressure, id, none (also on the page)"},
        {"--range", "LO:HI", "fixed colour range in the field's unit (default: automatic)"},
        {"--every", "S", "a frame every S seconds of simulated time"},
        {"--every-steps", "N", "a frame every N steps (default 1)"},
        {"--until", "S", "stop stepping at simulated time S (the page stays)"},
        {"--fps", "N", "at most N frames a second to the page (default 60)"},
        {"--encoding", "E", "on the wire from sphd: f32 (default), f16, q16"},
        {"--surface", "",
         "also the fluid's surface (mesh, 2D outline), made by sphd; the\n"
         "page's surface switch turns it on and off"},
        {"--surface-params", "LIST",
         "voxel=F,radius=F,closing=F,smoothing=N,adaptivity=F (docs/surfaces.md)"},
        {"--play", "", "NAME: start stepping at once (default: watch)"},
        {"--watch", "", "SCENE.json: start paused (the page's play button steps)"},
        {"--keep", "", "SCENE.json: keep the session on exit instead of deleting it"}},
       "sphctl view scenes/dam_break_2d.json --color-by pressure --range 0:20000"},
  };
  return kCommands;
}

const CommandDoc* find_command(const std::string& name) {
  for (const CommandDoc& c : commands()) {
    if (c.name == name) return &c;
  }
  return nullptr;
}

// "  --until S          doc", the name column `width` wide.
std::string flag_lines(const std::vector<FlagDoc>& flags, size_t width) {
  std::string out;
  for (const FlagDoc& f : flags) {
    std::string head = std::string(f.name);
    if (!f.value.empty()) absl::StrAppend(&head, " ", f.value);
    head.resize(std::max(width, head.size() + 1), ' ');
    // A doc's further lines under its first.
    const std::string doc =
        absl::StrReplaceAll(f.doc, {{"\n", "\n" + std::string(2 + head.size(), ' ')}});
    absl::StrAppend(&out, "  ", head, doc, "\n");
  }
  return out;
}

std::string global_usage() {
  std::string out =
      "sphctl: drive sphd, the WCSPH simulation server.\n\n"
      "usage: sphctl [global flags] COMMAND [flags] [args]\n"
      "       sphctl COMMAND --help      that command's flags and an example\n\n"
      "commands:\n";
  for (const CommandDoc& c : commands()) {
    std::string head = absl::StrCat(c.name, c.args.empty() ? "" : " ", c.args);
    const std::vector<absl::string_view> lines = absl::StrSplit(c.summary, '\n');
    if (head.size() <= 26) {
      head.resize(28, ' ');
      absl::StrAppend(&out, "  ", head, lines[0], "\n");
    } else {
      absl::StrAppend(&out, "  ", head, "\n", std::string(30, ' '), lines[0], "\n");
    }
    for (size_t i = 1; i < lines.size(); ++i) {
      absl::StrAppend(&out, std::string(30, ' '), lines[i], "\n");
    }
  }
  absl::StrAppend(&out, "\nframe flags (stream, snapshot, run):\n",
                  flag_lines(frame_flags("of position,velocity,density,pressure,kind,id (default "
                                         "position; run: the first four)",
                                         false),
                             16),
                  flag_lines({kLatestFlag,
                              {"--watch", "", "stream: watch frames another client produces"},
                              {"--keep", "", "run: keep the session instead of deleting it"}},
                             16));
  absl::StrAppend(&out, R"(
global flags:
  --server HOST:PORT  sphd's address (default $SPHCTL_SERVER or 127.0.0.1:50051)
  --token T           bearer token (default $SPHCTL_TOKEN)
  --token-file F      read the bearer token from a file
  --tls-ca PEM        use TLS, trusting this CA certificate
  --timeout S         deadline per call in seconds (default: none)
  --json              results as JSON lines on stdout (integers as numbers), errors as JSON
                      on stderr
  -q, --quiet         no progress or informational lines
  --help, --version

exit codes:
  0 success   1 error   2 usage   3 not found   4 invalid scene or request
  5 diverged  6 unavailable   7 unauthenticated   130 interrupted (run)
  (view ends with Ctrl-C or SIGTERM and exits 0)
)");
  return out;
}

std::string command_usage(const CommandDoc& c) {
  std::string out = absl::StrCat("usage: sphctl [global flags] ", c.name, c.args.empty() ? "" : " ",
                                 c.args, "\n\n", c.summary, ".\n");
  if (!c.flags.empty()) {
    size_t width = 0;
    for (const FlagDoc& f : c.flags) width = std::max(width, f.name.size() + f.value.size() + 3);
    absl::StrAppend(&out, "\nflags:\n", flag_lines(c.flags, width));
  }
  absl::StrAppend(&out, "\nglobal flags (--server, --token, --json, ...): see sphctl --help\n",
                  "\nexample:\n  ", c.example, "\n");
  return out;
}

// The flags a command's parser accepts: its own, and the global switches that may follow it.
FlagSpec flag_spec(const CommandDoc& c) {
  FlagSpec spec = {
      {"--json", false}, {"-q", false}, {"--quiet", false}, {"--help", false}, {"-h", false}};
  for (const FlagDoc& f : c.flags) spec[std::string(f.name)] = !f.value.empty();
  return spec;
}

const FlagSpec kGlobalFlags = {{"--server", true}, {"--token", true},   {"--token-file", true},
                               {"--tls-ca", true}, {"--timeout", true}, {"--json", false},
                               {"-q", false},      {"--quiet", false},  {"--help", false},
                               {"-h", false},      {"--version", false}};

bool parse_double(const std::string& s, double* out) {
  char* end = nullptr;
  *out = std::strtod(s.c_str(), &end);
  return !s.empty() && end && *end == '\0' && std::isfinite(*out);
}

bool parse_int(const std::string& s, int64_t* out) {
  char* end = nullptr;
  *out = std::strtoll(s.c_str(), &end, 10);
  return !s.empty() && end && *end == '\0';
}

// The parts of a frame request and where frames go, from the frame flags.
struct FrameOutput {
  v1::FrameRequestOptions request;
  std::string format = "vtp";
  std::string out = "frames";
  client::RenderOptions render;
  SurfaceOutput surface;
};

absl::Status parse_frame_output(const Args& a, bool single_file, FrameOutput* fo,
                                const std::string& default_fields = "position") {
  std::string fields = a.get("--fields", default_fields);
  for (const auto& f : absl::StrSplit(fields, ',', absl::SkipEmpty())) {
    const std::string name(f);
    v1::Field v;
    if (name == "position")
      v = v1::FIELD_POSITION;
    else if (name == "velocity")
      v = v1::FIELD_VELOCITY;
    else if (name == "density")
      v = v1::FIELD_DENSITY;
    else if (name == "pressure")
      v = v1::FIELD_PRESSURE;
    else if (name == "kind")
      v = v1::FIELD_KIND;
    else if (name == "id")
      v = v1::FIELD_ID;
    else {
      return absl::InvalidArgumentError("--fields: unknown field '" + name +
                                        "' (position, velocity, density, pressure, kind, id)");
    }
    fo->request.add_fields(v);
  }
  const std::string enc = a.get("--encoding", "f32");
  if (enc == "f32")
    fo->request.set_encoding(v1::ENCODING_FLOAT32);
  else if (enc == "f16")
    fo->request.set_encoding(v1::ENCODING_FLOAT16);
  else if (enc == "q16")
    fo->request.set_encoding(v1::ENCODING_QUANTIZED16);
  else
    return absl::InvalidArgumentError("--encoding: must be f32, f16 or q16, got " + enc);
  if (a.has("--solids")) fo->request.set_particles(v1::PARTICLE_SET_ALL);
  fo->out = a.get("--out", single_file ? "" : "frames");
  std::string fmt = a.get("--format", "");
  if (fmt.empty() && single_file && !fo->out.empty()) {
    fmt = std::filesystem::path(fo->out).extension().string();
    if (!fmt.empty()) fmt = fmt.substr(1);
  }
  fo->format = fmt.empty() ? "vtp" : fmt;
  if (fo->format != "vtp" && fo->format != "ply" && fo->format != "csv" && fo->format != "raw" &&
      fo->format != "png" && fo->format != "obj") {
    return absl::InvalidArgumentError("--format: must be vtp, ply, csv, raw, png or obj, got " +
                                      fo->format);
  }
  fo->render.color_field = a.get("--color-by", "speed");
  if (a.has("--range")) {
    auto r = view::parse_range(a.get("--range"));
    if (!r.ok()) return r.status();
    fo->render.lo = r->lo;
    fo->render.hi = r->hi;
  }
  if (a.has("--size")) {
    int w = 0, h = 0;
    if (std::sscanf(a.get("--size").c_str(), "%dx%d", &w, &h) != 2 || w < 16 || h < 16 ||
        w > 8192 || h > 8192) {
      return absl::InvalidArgumentError("--size: must be WxH within 16..8192, got " +
                                        a.get("--size"));
    }
    fo->render.width = w;
    fo->render.height = h;
  }
  auto need = [&](v1::Field f) {
    for (int x : fo->request.fields()) {
      if (x == f) return;
    }
    fo->request.add_fields(f);
  };
  // The formats that place particles need their positions, asked for or not.
  if (fo->format == "vtp" || fo->format == "ply" || fo->format == "png") need(v1::FIELD_POSITION);
  // Fields the PNG colouring needs.
  if (fo->format == "png") {
    const std::string& c = fo->render.color_field;
    if (c == "speed" || c == "vx" || c == "vy" || c == "vz") need(v1::FIELD_VELOCITY);
    if (c == "density") need(v1::FIELD_DENSITY);
    if (c == "pressure") need(v1::FIELD_PRESSURE);
    if (c == "kind") need(v1::FIELD_KIND);
    if (c == "id") need(v1::FIELD_ID);
  }
  return parse_surface_output(a, fo->format, &fo->request, &fo->surface);
}

// Writes one frame to `path` in `format` (vtp, ply, csv or png).
absl::Status write_frame_file(const std::string& format, const client::DecodedFrame& f,
                              const std::string& path, const std::array<double, 3>& lo,
                              const std::array<double, 3>& hi,
                              const client::RenderOptions& render) {
  if (format == "vtp") return client::write_vtp(f, path);
  if (format == "ply") return client::write_ply(f, path);
  if (format == "csv") return client::write_csv(f, path);
  if (format == "png") return client::render_png(f, lo, hi, render, path);
  if (format == "raw") {
    // Written beside the file and renamed over it once complete, as the other writers do.
    const std::string tmp = path + ".part";
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    if (!out) return absl::PermissionDeniedError(path + ": cannot write: " + std::strerror(errno));
    absl::Status st = client::write_raw(f, out);
    out.close();
    if (st.ok() && !out) st = absl::DataLossError(path + ": write failed");
    std::error_code ec;
    if (st.ok()) std::filesystem::rename(tmp, path, ec);
    if (st.ok() && ec) st = absl::PermissionDeniedError(path + ": cannot write: " + ec.message());
    if (!st.ok()) std::remove(tmp.c_str());
    return st;
  }
  return absl::InvalidArgumentError("--format: cannot write " + format + " to a file");
}

// Writes decoded frames in the chosen format: one file per frame in a folder (a .pvd
// collection beside .vtp files), or the raw stream on stdout.
class FrameSink {
 public:
  FrameSink(const FrameOutput& fo, std::array<double, 3> lo, std::array<double, 3> hi)
      : fo_(fo), lo_(lo), hi_(hi), pvd_(fo.out, "frames"), surfaces_pvd_(fo.out, "surfaces") {}

  absl::Status open() {
    if (fo_.format == "raw") return absl::OkStatus();
    std::error_code ec;
    std::filesystem::create_directories(fo_.out, ec);
    if (ec)
      return absl::PermissionDeniedError("--out: cannot create " + fo_.out + ": " + ec.message());
    return absl::OkStatus();
  }

  // Returns the file written ("" for raw).
  absl::StatusOr<std::string> write(const client::DecodedFrame& f, int64_t index) {
    if (fo_.format == "raw") {
      if (absl::Status st = client::write_raw(f, std::cout); !st.ok()) return st;
      std::cout.flush();
      return std::string();
    }
    std::string path;
    if (fo_.surface.on) {
      // surface_NNNNNN.EXT beside frame_NNNNNN.EXT; VTP ones in their own surfaces.pvd.
      const std::string name = client::surface_file_name(index, fo_.format);
      path = (std::filesystem::path(fo_.out) / name).string();
      if (absl::Status st = write_surface_file(fo_.format, f, path); !st.ok()) return st;
      if (fo_.format == "vtp") {
        surfaces_pvd_.add(f.header.time(), name);
        if (absl::Status s2 = surfaces_pvd_.write(); !s2.ok()) return s2;
      }
      if (fo_.surface.only) return path;
    }
    const std::string name = client::frame_file_name(index, fo_.format);
    path = (std::filesystem::path(fo_.out) / name).string();
    if (absl::Status st = write_frame_file(fo_.format, f, path, lo_, hi_, fo_.render); !st.ok()) {
      return st;
    }
    if (fo_.format == "vtp") {
      pvd_.add(f.header.time(), name);
      if (absl::Status s2 = pvd_.write(); !s2.ok()) return s2;
    }
    return path;
  }

  // The next frame written is frame `index` (a resumed stream): the collection forgets the
  // frames from there on, which are written again.
  void rewind(int64_t index) {
    if (fo_.format == "vtp") pvd_.keep_first(static_cast<size_t>(index));
    if (fo_.format == "vtp") surfaces_pvd_.keep_first(static_cast<size_t>(index));
  }

 private:
  FrameOutput fo_;
  std::array<double, 3> lo_, hi_;
  client::PvdCollection pvd_;
  client::PvdCollection surfaces_pvd_;
};

// Informational lines, like the progress bar, only for a person at a terminal.
bool interactive(const Globals& g) { return !g.quiet && ::isatty(2); }

struct Context {
  Globals g;
  std::unique_ptr<Client> client;
  Interrupts* interrupts = nullptr;  // set for run: Ctrl-C cancels its calls
  bool interrupted() const { return interrupts != nullptr && interrupts->fired(); }
};

// While in scope, Ctrl-C cancels the call of `ctx` (for the commands that take interrupts).
class CancelOnInterrupt {
 public:
  CancelOnInterrupt(const Context& c, grpc::ClientContext* ctx) : interrupts_(c.interrupts) {
    if (interrupts_ != nullptr) interrupts_->set_call(ctx);
  }
  CancelOnInterrupt(const CancelOnInterrupt&) = delete;
  CancelOnInterrupt& operator=(const CancelOnInterrupt&) = delete;
  ~CancelOnInterrupt() {
    if (interrupts_ != nullptr) interrupts_->set_call(nullptr);
  }

 private:
  Interrupts* interrupts_;
};

void print_line(const Context& c, const google::protobuf::Message& m, const std::string& human) {
  if (c.g.json) {
    std::printf("%s\n", to_json_line(m).c_str());
  } else if (!human.empty()) {
    std::printf("%s\n", human.c_str());
  }
}

int grpc_fail(const Context& c, const grpc::Status& st, const std::string& prefix = "") {
  return fail(c.g, exit_code_for(st), prefix + describe(c.g, st));
}

// "LINE:COL" of the one place `needle` stands in `text`, or of its first place after `key` when
// `key` stands once; "" when neither says where.
std::string place_of(const std::string& text, const std::string& needle, const std::string& key) {
  size_t at = text.find(needle);
  if (at == std::string::npos) return "";
  if (text.find(needle, at + 1) != std::string::npos) {
    const size_t k = key.empty() ? std::string::npos : text.find(key);
    if (k == std::string::npos || text.find(key, k + 1) != std::string::npos) return "";
    at = text.find(needle, k + key.size());
    if (at == std::string::npos) return "";
  }
  const int line = 1 + static_cast<int>(std::count(text.begin(), text.begin() + at, '\n'));
  const size_t nl = text.rfind('\n', at);
  const size_t col = nl == std::string::npos ? at + 1 : at - nl;
  return absl::StrFormat("%d:%d", line, col);
}

// Protobuf's message for a file that is JSON but not a Scene ('(fluid.kernel): invalid value
// "X" for type type.googleapis.com/sph.v1.Kernel', '(fluid) eos: Cannot find field.'), with the
// place in the file ("LINE:COL: ", when it can be told) and, for an enum, its valid values.
std::string explain_scene_json_error(const std::string& message, const std::string& text) {
  std::string out = message, place;
  // The field path in parentheses, then (for an unknown field) its name.
  std::string path, name;
  if (message.size() > 1 && message[0] == '(') {
    const size_t close = message.find(')');
    if (close != std::string::npos) {
      path = message.substr(1, close - 1);
      if (message.compare(close, 2, ") ") == 0) {
        name = message.substr(close + 2, message.find(':', close) - close - 2);
      }
    }
  }
  std::string last = path.substr(path.rfind('.') == std::string::npos ? 0 : path.rfind('.') + 1);
  last = last.substr(0, last.find('['));
  if (const size_t v = message.find("invalid value \""); v != std::string::npos) {
    const size_t end = message.find('"', v + 15);
    if (end != std::string::npos) {
      place = place_of(text, message.substr(v + 14, end - v - 13), "\"" + last + "\"");
    }
    constexpr std::string_view kType = "for type type.googleapis.com/";
    if (const size_t t = message.find(kType); t != std::string::npos) {
      const std::string type = message.substr(t + kType.size());
      if (const auto* e =
              google::protobuf::DescriptorPool::generated_pool()->FindEnumTypeByName(type)) {
        std::vector<std::string> values;
        for (int i = 0; i < e->value_count(); ++i) {
          if (!absl::EndsWith(e->value(i)->name(), "_UNSPECIFIED")) {
            values.push_back(e->value(i)->name());
          }
        }
        absl::StrAppend(&out, "; valid values: ", absl::StrJoin(values, ", "));
      }
    }
  } else if (!name.empty() && absl::StrContains(message, "Cannot find field")) {
    place = place_of(text, "\"" + name + "\"", "\"" + last + "\"");
  }
  return place.empty() ? out : place + ": " + out;
}

absl::StatusOr<v1::Scene> load_scene(const std::string& path) {
  auto text = read_file(path, "the scene file");
  if (!text.ok()) return text.status();
  v1::Scene scene;
  google::protobuf::util::JsonParseOptions o;
  o.ignore_unknown_fields = false;
  const auto st = google::protobuf::util::JsonStringToMessage(*text, &scene, o);
  if (st.ok()) return scene;
  // Protobuf's parser says neither line nor column; a file that is not JSON is located here.
  if (const auto e = client::find_json_syntax_error(*text)) {
    return absl::InvalidArgumentError(
        absl::StrFormat("%s:%d:%d: not valid JSON: %s", path, e->line, e->column, e->what));
  }
  std::string why = explain_scene_json_error(std::string(st.message()), *text);
  // ("path:LINE:COL: ..." when the place is known.)
  const bool placed = !why.empty() && std::isdigit(static_cast<unsigned char>(why[0]));
  return absl::InvalidArgumentError(absl::StrCat(
      path, placed ? ":" : ": ", placed ? why.substr(0, why.find(' ') + 1) : "",
      "not a valid sph.v1.Scene in JSON: ", placed ? why.substr(why.find(' ') + 1) : why));
}

std::string describe_session(const v1::Session& s) {
  return absl::StrFormat("%s  %s  %dD  %d fluid + %d solid  t = %.6g s  step %d", s.name(),
                         s.state() == v1::SESSION_STATE_DIVERGED ? "DIVERGED" : "READY",
                         s.facts().dimension(), s.facts().num_fluid(), s.facts().num_solid(),
                         s.diagnostics().time(), s.diagnostics().step());
}

absl::StatusOr<v1::Session> fetch_session(Context& c, const std::string& name) {
  auto ctx = c.client->context();
  v1::GetSessionRequest req;
  req.set_name(name);
  v1::GetSessionResponse resp;
  grpc::Status st = c.client->stub()->GetSession(ctx.get(), req, &resp);
  if (!st.ok()) return to_absl(c.g, st);
  return resp.session();
}

int cmd_health(Context& c, const Args&) {
  auto stub = grpc::health::v1::Health::NewStub(c.client->channel());
  auto ctx = c.client->context(c.g.timeout > 0 ? c.g.timeout : 5.0);
  grpc::health::v1::HealthCheckResponse resp;
  grpc::Status st = stub->Check(ctx.get(), grpc::health::v1::HealthCheckRequest(), &resp);
  if (!st.ok()) {
    const std::string m = describe(c.g, st);
    return fail(c.g, exit_code_for(st), m == st.error_message() ? c.g.server + ": " + m : m);
  }
  const bool serving = resp.status() == grpc::health::v1::HealthCheckResponse::SERVING;
  print_line(c, resp, serving ? "SERVING" : "NOT_SERVING");
  return serving ? kOk : kUnavailable;
}

int cmd_info(Context& c, const Args&) {
  auto ctx = c.client->context();
  v1::GetServerInfoResponse resp;
  grpc::Status st = c.client->stub()->GetServerInfo(ctx.get(), v1::GetServerInfoRequest(), &resp);
  if (!st.ok()) return grpc_fail(c, st);
  print_line(
      c, resp,
      absl::StrFormat(
          "sphd %s: %d sessions, %d particles, %.1f MiB; limits: %d sessions, %d "
          "particles and %.1f MiB per session, %.1f MiB in total, %d steps per call; "
          "auth %s",
          resp.version(), resp.sessions(), resp.total_particles(), resp.total_bytes() / 1048576.0,
          resp.limits().max_sessions(), resp.limits().max_particles_per_session(),
          resp.limits().max_session_bytes() / 1048576.0,
          resp.limits().max_total_bytes() / 1048576.0, resp.limits().max_steps_per_call(),
          resp.auth_required() ? "required" : "off") +
          (resp.has_state_dir()
               ? absl::StrFormat("; state dir %s, %d sessions failing to write%s",
                                 resp.state_dir().path(), resp.state_dir().sessions_failing(),
                                 resp.state_dir().last_error().empty()
                                     ? ""
                                     : " (" + resp.state_dir().last_error() + ")")
               : ""));
  if (!c.g.json && resp.scene_choices_size() > 0) {
    std::printf("scene choices:\n");
    for (const v1::SceneChoice& choice : resp.scene_choices()) {
      std::printf("  %s: %s\n", choice.field().c_str(),
                  absl::StrJoin(choice.options(), ", ").c_str());
    }
  }
  return kOk;
}

absl::StatusOr<v1::Session> create_session(Context& c, const std::string& path) {
  auto scene = load_scene(path);
  if (!scene.ok()) return scene.status();
  auto ctx = c.client->context();
  v1::CreateSessionRequest req;
  *req.mutable_scene() = *scene;
  v1::CreateSessionResponse resp;
  grpc::Status st;
  {
    const CancelOnInterrupt cancel(c, ctx.get());
    st = c.client->stub()->CreateSession(ctx.get(), req, &resp);
  }
  if (!st.ok()) {
    const std::string prefix =
        st.error_code() == grpc::StatusCode::INVALID_ARGUMENT ? path + ": " : "";
    return absl::Status(static_cast<absl::StatusCode>(st.error_code()), prefix + describe(c.g, st));
  }
  // Where the scene leaves the recipe (docs/recipe.md): the session runs, the user is told.
  for (const std::string& w : resp.session().facts().warnings()) {
    std::fprintf(stderr, "sphctl: %s: warning: %s\n", path.c_str(), w.c_str());
  }
  return resp.session();
}

int cmd_create(Context& c, const Args& a) {
  if (a.positional.size() != 1) return fail(c.g, kUsage, "usage: sphctl create SCENE.json");
  auto s = create_session(c, a.positional[0]);
  if (!s.ok()) return fail(c.g, exit_code_for(s.status()), std::string(s.status().message()));
  v1::Session out = *s;
  out.clear_scene();
  print_line(c, out, s->name());
  return kOk;
}

int cmd_list(Context& c, const Args&) {
  auto ctx = c.client->context();
  v1::ListSessionsResponse resp;
  grpc::Status st = c.client->stub()->ListSessions(ctx.get(), v1::ListSessionsRequest(), &resp);
  if (!st.ok()) return grpc_fail(c, st);
  for (const auto& s : resp.sessions()) print_line(c, s, describe_session(s));
  return kOk;
}

int cmd_get(Context& c, const Args& a) {
  if (a.positional.size() != 1) return fail(c.g, kUsage, "usage: sphctl get NAME");
  auto s = fetch_session(c, session_name(a.positional[0]));
  if (!s.ok()) return fail(c.g, exit_code_for(s.status()), std::string(s.status().message()));
  std::string line = describe_session(*s);
  // With sphd --state_dir: where the session stands on disk.
  if (s->has_durability()) {
    const v1::Durability& d = s->durability();
    line += d.saved_step() < 0 ? "  not on disk yet"
                               : absl::StrFormat("  on disk at step %d", d.saved_step());
    if (!d.last_error().empty()) {
      line += absl::StrFormat(" (%d writes failed: %s)", d.failed_writes(), d.last_error());
    }
  }
  print_line(c, *s, line);
  return kOk;
}

int cmd_simple(Context& c, const Args& a, const std::string& what) {
  if (a.positional.size() != 1) return fail(c.g, kUsage, "usage: sphctl " + what + " NAME");
  const std::string name = session_name(a.positional[0]);
  auto ctx = c.client->context();
  grpc::Status st;
  if (what == "reset") {
    v1::ResetSessionRequest req;
    req.set_name(name);
    v1::ResetSessionResponse resp;
    st = c.client->stub()->ResetSession(ctx.get(), req, &resp);
    if (st.ok()) print_line(c, resp.session(), describe_session(resp.session()));
  } else {
    v1::DeleteSessionRequest req;
    req.set_name(name);
    v1::DeleteSessionResponse resp;
    st = c.client->stub()->DeleteSession(ctx.get(), req, &resp);
    if (st.ok()) print_line(c, req, "deleted " + name);
  }
  return st.ok() ? kOk : grpc_fail(c, st);
}

int cmd_step(Context& c, const Args& a) {
  if (a.positional.size() != 1 || (a.has("--steps") == a.has("--until"))) {
    return fail(c.g, kUsage, "usage: sphctl step NAME (--steps N | --until SECONDS)");
  }
  int64_t steps = 0;
  double until = 0;
  if (a.has("--steps") && !parse_int(a.get("--steps"), &steps)) {
    return fail(c.g, kUsage, "--steps: not an integer");
  }
  if (a.has("--until") && !parse_double(a.get("--until"), &until)) {
    return fail(c.g, kUsage, "--until: not a number");
  }
  // At a terminal a long step is split into pieces so a progress bar can follow it; otherwise
  // it is one call.
  const std::string name = session_name(a.positional[0]);
  double t0 = 0;
  int pieces = 1;
  if (interactive(c.g)) {
    auto s = fetch_session(c, name);
    if (!s.ok()) return fail(c.g, exit_code_for(s.status()), std::string(s.status().message()));
    t0 = s->diagnostics().time();
    pieces = 50;
  }
  Progress progress(c.g, a.has("--until") ? until : static_cast<double>(steps),
                    a.has("--until") ? "s" : "steps");
  v1::StepSessionResponse total;
  double wall = 0;
  int64_t taken = 0;
  for (int k = 1; k <= pieces; ++k) {
    v1::StepSessionRequest req;
    req.set_name(name);
    if (a.has("--steps")) {
      const int64_t target = steps * k / pieces;
      if (target - taken <= 0 && k < pieces) continue;
      req.set_steps(k == 1 && pieces == 1 ? steps : target - taken);
    } else {
      req.set_until_time(k == pieces ? until : t0 + (until - t0) * k / pieces);
    }
    auto ctx = c.client->context();
    v1::StepSessionResponse resp;
    grpc::Status st = c.client->stub()->StepSession(ctx.get(), req, &resp);
    if (!st.ok()) return grpc_fail(c, st);
    taken += resp.steps_taken();
    wall += resp.wall_seconds();
    total = resp;
    progress.update(a.has("--until") ? resp.diagnostics().time() : static_cast<double>(taken), 0,
                    resp.diagnostics().step());
    if (resp.state() == v1::SESSION_STATE_DIVERGED || resp.truncated()) break;
  }
  total.set_steps_taken(taken);
  total.set_wall_seconds(wall);
  const auto& d = total.diagnostics();
  print_line(c, total,
             absl::StrFormat("%d steps in %.3f s: t = %.6g s, step %d, dt = %.3g s, max|v| = "
                             "%.3g m/s, max density error %.2f%%%s",
                             total.steps_taken(), total.wall_seconds(), d.time(), d.step(), d.dt(),
                             d.max_speed(), 100 * d.max_density_error(),
                             total.truncated() ? " (truncated)" : ""));
  if (total.state() == v1::SESSION_STATE_DIVERGED) {
    return fail(c.g, kDiverged, "diverged: " + total.diagnosis().message());
  }
  return kOk;
}

// Streams frames of `name` into `sink`; the common part of stream and run.
// Ctrl-C (with interrupts on) ends it with kInterrupted and no message; *frames_written counts
// the frames written.
int stream_frames(Context& c, const std::string& name, const Args& a, const FrameOutput& fo,
                  double until, FrameSink* sink, int64_t* frames_written = nullptr) {
  v1::StreamFramesRequest req;
  req.set_name(name);
  *req.mutable_frame() = fo.request;
  if (a.has("--every")) {
    double e = 0;
    if (!parse_double(a.get("--every"), &e)) return fail(c.g, kUsage, "--every: not a number");
    req.set_every_time(e);
  }
  if (a.has("--every-steps")) {
    int64_t n = 0;
    if (!parse_int(a.get("--every-steps"), &n))
      return fail(c.g, kUsage, "--every-steps: not an integer");
    req.set_every_steps(n);
  }
  if (until > 0) req.set_until_time(until);
  if (a.has("--frames")) {
    int64_t n = 0;
    if (!parse_int(a.get("--frames"), &n)) return fail(c.g, kUsage, "--frames: not an integer");
    req.set_max_frames(n);
  }
  if (a.has("--latest")) req.set_delivery(v1::DELIVERY_LATEST_ONLY);
  if (a.has("--watch")) req.set_watch(true);
  const bool resume = a.has("--resume");
  double resume_timeout = 300;
  if (a.has("--resume-timeout") &&
      (!parse_double(a.get("--resume-timeout"), &resume_timeout) || resume_timeout < 0)) {
    return fail(c.g, kUsage, "--resume-timeout: must be a number of seconds >= 0");
  }
  if (resume && req.watch()) return fail(c.g, kUsage, "--resume: not with --watch");
  // Where the frame grid starts (frame k at t0 + k every, or step s0 + k every_steps), so that a
  // resumed stream lands its frames where this one would have.
  double t0 = 0;
  int64_t s0 = 0;
  if (resume) {
    auto s = fetch_session(c, name);
    if (!s.ok()) return fail(c.g, exit_code_for(s.status()), std::string(s.status().message()));
    t0 = s->diagnostics().time();
    s0 = s->diagnostics().step();
  }
  const int64_t max_frames = req.max_frames();
  Progress progress(c.g, until);
  int64_t frames = 0;
  struct Count {  // reports the frames written on every way out
    int64_t* out;
    const int64_t& n;
    ~Count() {
      if (out != nullptr) *out = n;
    }
  } count{frames_written, frames};
  std::optional<v1::Diagnosis> diagnosis;
  while (true) {  // one pass per stream: the first, then one per resume
    auto ctx = c.client->context();
    const CancelOnInterrupt cancel(c, ctx.get());
    auto reader = c.client->stub()->StreamFrames(ctx.get(), req);
    client::FrameAssembler assembler;
    v1::StreamFramesResponse msg;
    while (reader->Read(&msg)) {
      if (msg.has_diagnosis()) diagnosis = msg.diagnosis();
      if (!msg.has_chunk()) continue;
      auto frame = assembler.add(msg.chunk());
      if (!frame.ok()) {
        ctx->TryCancel();
        return fail(c.g, kError,
                    "bad frame from the server: " + std::string(frame.status().message()));
      }
      if (!*frame) continue;
      auto file = sink->write(**frame, frames);
      if (!file.ok()) {
        ctx->TryCancel();
        return fail(c.g, kError, std::string(file.status().message()));
      }
      const v1::FrameHeader& h = (*frame)->header;
      if (c.g.json && fo.format != "raw") {
        std::printf(
            "{\"frame\":%ld,\"step\":%ld,\"time\":%.17g,\"particles\":%ld,"
            "\"frames_missed\":%ld,\"file\":\"%s\",\"diagnostics\":%s}\n",
            static_cast<long>(frames), static_cast<long>(h.step()), h.time(),
            static_cast<long>(h.num_particles()), static_cast<long>(h.frames_missed()),
            file->c_str(), to_json_line(h.diagnostics()).c_str());
        std::fflush(stdout);
      }
      ++frames;
      progress.update(h.time(), frames, h.step());
    }
    grpc::Status st = reader->Finish();
    if (c.interrupted()) return kInterrupted;
    if (st.ok() || !resume || st.error_code() != grpc::StatusCode::UNAVAILABLE) {
      if (!st.ok()) return grpc_fail(c, st);
      break;
    }
    // The server went away: wait for it, find the session at its last checkpoint, and stream on
    // from the first frame at or after it, numbered as the uninterrupted stream numbered it.
    std::fprintf(stderr,
                 "sphctl: %s: the stream ended (%s); waiting up to %g s for it (--resume)\n",
                 name.c_str(), describe(c.g, st).c_str(), resume_timeout);
    const auto give_up = std::chrono::steady_clock::now() +
                         std::chrono::milliseconds(static_cast<int64_t>(1000 * resume_timeout));
    absl::StatusOr<v1::Session> back;
    while (true) {
      back = fetch_session(c, name);
      if (back.ok() || exit_code_for(back.status()) != kUnavailable || c.interrupted() ||
          std::chrono::steady_clock::now() >= give_up) {
        break;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(250));
    }
    if (c.interrupted()) return kInterrupted;
    if (!back.ok()) {
      const bool gone = back.status().code() == absl::StatusCode::kNotFound;
      return fail(c.g, exit_code_for(back.status()),
                  gone ? name +
                             ": the server is back without the session (it keeps sessions "
                             "across a restart only with sphd --state_dir)"
                       : "--resume: " + std::string(back.status().message()));
    }
    const double t = back->diagnostics().time();
    const int64_t step = back->diagnostics().step();
    int64_t k = 0;
    if (req.every_time() > 0) {
      k = first_frame_on_grid(t0, req.every_time(), t);
      req.set_every_time_origin(t0);
    } else {
      k = first_frame_on_step_grid(s0, req.every_steps(), step);
      req.set_every_steps_origin(s0);
    }
    if (max_frames > 0) {
      if (k >= max_frames) break;
      req.set_max_frames(max_frames - k);
    }
    std::fprintf(stderr,
                 "sphctl: %s: back at step %ld, t = %.6g s; resuming at frame %ld (%ld written "
                 "before)\n",
                 name.c_str(), static_cast<long>(step), t, static_cast<long>(k),
                 static_cast<long>(frames));
    frames = k;
    sink->rewind(k);
    diagnosis.reset();
  }
  if (diagnosis) return fail(c.g, kDiverged, "diverged: " + diagnosis->message());
  if (interactive(c.g) && !c.g.json && fo.format != "raw" && c.interrupts == nullptr) {
    std::fprintf(stderr, "%ld frames written to %s\n", static_cast<long>(frames), fo.out.c_str());
  }
  return kOk;
}

std::array<double, 3> vec(const v1::Vec3& v) { return {v.x(), v.y(), v.z()}; }

// A 3D PNG's up: against the scene's gravity (y without gravity).
void set_png_up(const v1::Scene& scene, FrameOutput* fo) {
  const v1::Vec3& g = scene.gravity();
  if (g.x() != 0 || g.y() != 0 || g.z() != 0) fo->render.up = {-g.x(), -g.y(), -g.z()};
}

// Every probe sample of `name` from sample `since` on, paging through GetProbes.
absl::StatusOr<v1::ProbeSamples> fetch_probes(Context& c, const std::string& name, int64_t since) {
  v1::ProbeSamples all;
  bool first = true;
  while (true) {
    auto ctx = c.client->context();
    v1::GetProbesRequest req;
    req.set_name(name);
    req.set_since_sample(since);
    v1::GetProbesResponse resp;
    grpc::Status st = c.client->stub()->GetProbes(ctx.get(), req, &resp);
    if (!st.ok()) return to_absl(c.g, st);
    const v1::ProbeSamples& p = resp.samples();
    if (first) {
      *all.mutable_names() = p.names();
      all.set_first_sample(p.first_sample());
      all.set_samples_dropped(p.samples_dropped());
      first = false;
    }
    all.mutable_steps()->MergeFrom(p.steps());
    all.mutable_times()->MergeFrom(p.times());
    all.mutable_values()->MergeFrom(p.values());
    if (resp.next_sample() <= since || p.steps_size() == 0) break;
    since = resp.next_sample();
  }
  // The table and CSV writers index times and values by sample and probe.
  if (absl::Status st = client::check_probe_samples(all); !st.ok()) {
    return absl::DataLossError("bad probe samples from the server: " + std::string(st.message()));
  }
  return all;
}

// CSV with a header row step,time,<probe names> and one row per sample.
absl::Status write_probe_csv(const v1::ProbeSamples& p, const std::string& path) {
  std::ofstream out(path);
  if (!out) return absl::PermissionDeniedError(path + ": cannot write");
  out << "step,time";
  for (const std::string& n : p.names()) out << ',' << n;
  out << '\n';
  const int k = p.names_size();
  for (int i = 0; i < p.steps_size(); ++i) {
    out << p.steps(i) << ',' << absl::StrFormat("%.17g", p.times(i));
    for (int j = 0; j < k; ++j) out << ',' << absl::StrFormat("%.17g", p.values(i * k + j));
    out << '\n';
  }
  out.flush();
  if (!out) return absl::DataLossError(path + ": write failed");
  return absl::OkStatus();
}

int cmd_probes(Context& c, const Args& a) {
  if (a.positional.size() != 1) {
    return fail(c.g, kUsage, "usage: sphctl probes NAME [--since N] [--csv FILE]");
  }
  int64_t since = 0;
  if (a.has("--since") && (!parse_int(a.get("--since"), &since) || since < 0)) {
    return fail(c.g, kUsage, "--since: must be an integer >= 0");
  }
  auto p = fetch_probes(c, session_name(a.positional[0]), since);
  if (!p.ok()) return fail(c.g, exit_code_for(p.status()), std::string(p.status().message()));
  if (p->names_size() == 0 && interactive(c.g)) {
    std::fprintf(stderr, "%s has no probes (see Scene.probes)\n", a.positional[0].c_str());
  }
  if (p->samples_dropped() > since && interactive(c.g)) {
    std::fprintf(stderr, "%ld older samples were dropped (sphd --max_probe_samples)\n",
                 static_cast<long>(p->samples_dropped()));
  }
  if (a.has("--csv")) {
    const std::string path = a.get("--csv");
    if (absl::Status st = write_probe_csv(*p, path); !st.ok()) {
      return fail(c.g, kError, std::string(st.message()));
    }
    if (c.g.json) {
      std::printf("{\"file\":\"%s\",\"samples\":%d,\"first_sample\":%ld}\n", path.c_str(),
                  p->steps_size(), static_cast<long>(p->first_sample()));
    } else if (!c.g.quiet) {
      std::printf("%s\n", path.c_str());
    }
    return kOk;
  }
  if (c.g.json) {
    std::printf("%s\n", to_json_line(*p).c_str());
    return kOk;
  }
  // A table: one column per probe, widths from the names.
  const int k = p->names_size();
  std::vector<int> width(k);
  std::string line = absl::StrFormat("%10s %14s", "step", "time");
  for (int j = 0; j < k; ++j) {
    width[j] = std::max<int>(14, static_cast<int>(p->names(j).size()));
    line += absl::StrFormat(" %*s", width[j], p->names(j));
  }
  std::printf("%s\n", line.c_str());
  for (int i = 0; i < p->steps_size(); ++i) {
    line = absl::StrFormat("%10d %14.8g", p->steps(i), p->times(i));
    for (int j = 0; j < k; ++j) line += absl::StrFormat(" %*.8g", width[j], p->values(i * k + j));
    std::printf("%s\n", line.c_str());
  }
  return kOk;
}

int cmd_stream(Context& c, const Args& a) {
  if (a.positional.size() != 1) return fail(c.g, kUsage, "usage: sphctl stream NAME ...");
  FrameOutput fo;
  if (absl::Status st = parse_frame_output(a, false, &fo); !st.ok()) {
    return fail(c.g, kUsage, std::string(st.message()));
  }
  double until = 0;
  if (a.has("--until") && !parse_double(a.get("--until"), &until)) {
    return fail(c.g, kUsage, "--until: not a number");
  }
  auto s = fetch_session(c, session_name(a.positional[0]));
  if (!s.ok()) return fail(c.g, exit_code_for(s.status()), std::string(s.status().message()));
  set_png_up(s->scene(), &fo);
  FrameSink sink(fo, vec(s->scene().domain().lo()), vec(s->scene().domain().hi()));
  if (absl::Status st = sink.open(); !st.ok()) return fail(c.g, kError, std::string(st.message()));
  return stream_frames(c, s->name(), a, fo, until, &sink);
}

int cmd_run(Context& c, const Args& a) {
  if (a.positional.size() != 1 || !a.has("--until") ||
      (!a.has("--every") && !a.has("--every-steps"))) {
    return fail(c.g, kUsage,
                "usage: sphctl run SCENE.json --until SECONDS (--every SECONDS | --every-steps N) "
                "[flags] (see sphctl run --help)");
  }
  FrameOutput fo;
  if (absl::Status st = parse_frame_output(a, false, &fo, "position,velocity,density,pressure");
      !st.ok()) {
    return fail(c.g, kUsage, std::string(st.message()));
  }
  double until = 0;
  if (!parse_double(a.get("--until"), &until) || until <= 0) {
    return fail(c.g, kUsage, "--until: must be a number > 0");
  }
  auto s = create_session(c, a.positional[0]);
  if (!s.ok()) {
    if (c.interrupted()) return fail(c.g, kInterrupted, "interrupted; no session was created");
    return fail(c.g, exit_code_for(s.status()), std::string(s.status().message()));
  }
  const std::string& name = s->name();
  if (interactive(c.g) && !c.g.json) {
    std::fprintf(stderr, "%s: %ld fluid + %ld solid particles\n", name.c_str(),
                 static_cast<long>(s->facts().num_fluid()),
                 static_cast<long>(s->facts().num_solid()));
  }
  const auto wall_start = std::chrono::steady_clock::now();
  set_png_up(s->scene(), &fo);
  FrameSink sink(fo, vec(s->scene().domain().lo()), vec(s->scene().domain().hi()));
  int rc = kOk;
  int64_t frames = 0;
  if (absl::Status st = sink.open(); !st.ok()) {
    rc = fail(c.g, kError, std::string(st.message()));
  } else if (!c.interrupted()) {
    rc = stream_frames(c, name, a, fo, until, &sink, &frames);
  }
  const bool interrupted = c.interrupted();
  // The probe samples, also of a run that diverged (they show how it went).
  if (a.has("--probes") && (rc == kOk || rc == kDiverged) && !interrupted) {
    auto p = fetch_probes(c, name, 0);
    absl::Status st = p.ok() ? write_probe_csv(*p, a.get("--probes")) : p.status();
    if (!st.ok()) {
      rc = fail(c.g, exit_code_for(st), "--probes: " + std::string(st.message()));
    } else if (p->samples_dropped() > 0) {
      std::fprintf(stderr,
                   "sphctl: --probes: the first %ld samples were dropped (sphd "
                   "--max_probe_samples)\n",
                   static_cast<long>(p->samples_dropped()));
    }
  }
  // What the run did: its steps and their stepping time, as the server counts them (the
  // session started at step 0).
  const double wall =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - wall_start).count();
  auto done = fetch_session(c, name);
  const bool keep = a.has("--keep");
  std::string deleted_error;
  if (!keep) {
    auto ctx = c.client->context(interrupted ? 10.0 : -1);
    v1::DeleteSessionRequest req;
    req.set_name(name);
    v1::DeleteSessionResponse resp;
    const grpc::Status st = c.client->stub()->DeleteSession(ctx.get(), req, &resp);
    if (!st.ok()) deleted_error = describe(c.g, st);
  }
  // With raw frames stdout is the frame stream: the summary goes to stderr.
  std::FILE* summary_to = fo.format == "raw" ? stderr : stdout;
  if (c.g.json && done.ok()) {
    std::fprintf(summary_to,
                 "{\"session\":\"%s\",\"kept\":%s,\"frames\":%ld,\"steps\":%ld,\"time\":%.17g,"
                 "\"step_wall_seconds\":%.17g,\"wall_seconds\":%.17g,\"interrupted\":%s}\n",
                 name.c_str(), keep ? "true" : "false", static_cast<long>(frames),
                 static_cast<long>(done->diagnostics().step()), done->diagnostics().time(),
                 done->total_wall_seconds(), wall, interrupted ? "true" : "false");
  } else if (!c.g.json) {
    if (keep) std::fprintf(summary_to, "%s\n", name.c_str());
    if (!c.g.quiet && done.ok()) {
      std::fprintf(stderr,
                   "%s: %ld steps to t = %.6g s in %.3f s of stepping (%.3f s in all), "
                   "%ld frames in %s\n",
                   name.c_str(), static_cast<long>(done->diagnostics().step()),
                   done->diagnostics().time(), done->total_wall_seconds(), wall,
                   static_cast<long>(frames), fo.format == "raw" ? "stdout" : fo.out.c_str());
    }
  }
  std::fflush(summary_to);
  if (!deleted_error.empty()) {
    const int code = fail(c.g, kError, "could not delete " + name + ": " + deleted_error);
    if (rc == kOk) rc = code;
  }
  if (interrupted) {
    return fail(c.g, kInterrupted,
                keep ? "interrupted; kept " + name
                     : (deleted_error.empty() ? "interrupted; deleted " + name
                                              : "interrupted; " + name + " is left on the server"));
  }
  return rc;
}

// ---- view: the live view in a browser -----------------------------------------------------

// Between the view's feed (the main thread, reading the frame stream) and the web server's
// threads (the page's controls and state).
class ViewFeed {
 public:
  ViewFeed(view::ColorField color, std::optional<view::Range> fixed, bool play, bool surface)
      : color_(std::move(color)), fixed_(fixed), want_play_(play), want_surface_(surface) {}

  void set_server(view::ViewServer* server) { server_ = server; }

  // A frame from the stream: coloured, encoded and handed to the browsers.
  void on_frame(client::DecodedFrame f, bool stepping) {
    std::lock_guard<std::mutex> lock(m_);
    const double now =
        std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
    // Steps per second of wall time over the last two seconds of frames.
    rate_.push_back({now, f.header.step()});
    while (rate_.size() > 2 && now - rate_.front().first > 2.0) rate_.pop_front();
    missed_ += static_cast<uint64_t>(std::max<int64_t>(f.header.frames_missed(), 0));
    stepping_ = stepping && want_play_;
    last_ = std::move(f);
    publish_locked();
  }

  // The page's controls: "play", "pause", "color-by NAME", "surface on", "surface off".
  absl::Status control(const std::string& what, const std::vector<v1::Field>& fetched) {
    std::lock_guard<std::mutex> lock(m_);
    if (what == "surface on" || what == "surface off") {
      const bool on = what == "surface on";
      if (on != want_surface_) {
        want_surface_ = on;
        refetch_ = true;                           // paused: the current state, with or without
        if (call_ != nullptr) call_->TryCancel();  // the feed asks again
      }
      return absl::OkStatus();
    }
    if (what == "play" || what == "pause") {
      if (diverged_ && what == "play") {
        return absl::FailedPreconditionError("the session diverged; it cannot step on");
      }
      want_play_ = what == "play";
      if (call_ != nullptr) call_->TryCancel();  // the feed starts the other kind of stream
      if (!want_play_) {
        stepping_ = false;
        rate_.clear();
        publish_locked();  // the page shows it paused
      }
      return absl::OkStatus();
    }
    if (absl::StartsWith(what, "color-by ")) {
      auto f = view::find_color_field(what.substr(9));
      if (!f.ok()) return f.status();
      if (f->needs != v1::FIELD_UNSPECIFIED &&
          std::find(fetched.begin(), fetched.end(), f->needs) == fetched.end()) {
        return absl::InvalidArgumentError("--color-by " + f->name + ": needs the field " +
                                          v1::Field_Name(f->needs) + ", not in --fields");
      }
      color_ = *f;
      if (last_) publish_locked();
      return absl::OkStatus();
    }
    return absl::InvalidArgumentError("unknown control '" + what +
                                      "' (play, pause, color-by NAME, surface on, surface off)");
  }

  std::string state_json() {
    std::lock_guard<std::mutex> lock(m_);
    google::protobuf::Struct state;
    auto& f = *state.mutable_fields();
    f["playing"].set_bool_value(want_play_);
    f["stepping"].set_bool_value(stepping_);
    f["color_by"].set_string_value(color_.name);
    f["unit"].set_string_value(color_.unit);
    f["frames"].set_number_value(static_cast<double>(sequence_));
    f["step"].set_number_value(last_ ? static_cast<double>(last_->header.step()) : 0.0);
    f["time"].set_number_value(last_ ? last_->header.time() : 0.0);
    f["steps_per_second"].set_number_value(steps_per_second_locked());
    f["frames_missed"].set_number_value(static_cast<double>(missed_));
    f["browsers"].set_number_value(server_ ? server_->connections() : 0);
    f["status"].set_string_value(status_);
    f["surface"].set_bool_value(want_surface_);
    f["surface_faces"].set_number_value(
        last_ && last_->has_surface ? static_cast<double>(last_->num_surface_faces()) : 0.0);
    f["surface_seconds"].set_number_value(
        last_ && last_->has_surface ? last_->header.surface().wall_seconds() : 0.0);
    std::string out;
    (void)google::protobuf::util::MessageToJsonString(state, &out);
    return out;
  }

  bool want_play() {
    std::lock_guard<std::mutex> lock(m_);
    return want_play_;
  }
  bool want_surface() {
    std::lock_guard<std::mutex> lock(m_);
    return want_surface_;
  }
  // Whether the surface was switched since the last call: a paused view fetches the state again.
  bool take_refetch() {
    std::lock_guard<std::mutex> lock(m_);
    return std::exchange(refetch_, false);
  }
  void stop_playing(const std::string& status, bool diverged = false) {
    std::lock_guard<std::mutex> lock(m_);
    want_play_ = false;
    status_ = status;
    diverged_ = diverged_ || diverged;
  }
  void set_status(const std::string& status) {
    std::lock_guard<std::mutex> lock(m_);
    status_ = status;
  }
  bool has_frame() {
    std::lock_guard<std::mutex> lock(m_);
    return last_.has_value();
  }
  // The stream in progress, cancelled by play and pause (nullptr: none).
  void set_call(grpc::ClientContext* ctx) {
    std::lock_guard<std::mutex> lock(m_);
    call_ = ctx;
  }

 private:
  double steps_per_second_locked() const {
    if (rate_.size() < 2 || rate_.back().first <= rate_.front().first) return 0;
    return static_cast<double>(rate_.back().second - rate_.front().second) /
           (rate_.back().first - rate_.front().first);
  }

  void publish_locked() {
    if (!last_ || server_ == nullptr) return;
    const std::vector<float> values = view::color_values(*last_, color_);
    int64_t fluid = last_->num_particles;
    if (last_->kind.size() == static_cast<size_t>(last_->num_particles)) {
      fluid = std::count(last_->kind.begin(), last_->kind.end(), uint8_t{0});
    }
    view::MessageInfo info;
    info.steps_per_second = steps_per_second_locked();
    info.range = fixed_ ? *fixed_ : view::auto_range(values, fluid);
    info.stepping = stepping_;
    info.frames_missed = missed_;
    info.sequence = static_cast<uint32_t>(++sequence_);
    auto message = view::encode_message(*last_, values, info);
    if (message.ok()) server_->publish(*std::move(message));
  }

  std::mutex m_;
  view::ColorField color_;
  std::optional<view::Range> fixed_;
  bool want_play_;
  bool want_surface_;
  bool refetch_ = false;
  bool stepping_ = false;
  bool diverged_ = false;
  std::string status_;
  grpc::ClientContext* call_ = nullptr;
  std::optional<client::DecodedFrame> last_;
  std::deque<std::pair<double, int64_t>> rate_;  // (wall s, step)
  uint64_t missed_ = 0;
  int64_t sequence_ = 0;
  view::ViewServer* server_ = nullptr;
};

// What the page draws besides the particles, as JSON (GET /api/info).
std::string view_info_json(const v1::Session& s, bool own, const FrameOutput& fo,
                           const view::ColorField& color, const std::optional<view::Range>& fixed,
                           bool surface) {
  google::protobuf::Struct info;
  auto& f = *info.mutable_fields();
  const auto num = [](double v) {
    google::protobuf::Value x;
    x.set_number_value(v);
    return x;
  };
  const auto str = [](const std::string& v) {
    google::protobuf::Value x;
    x.set_string_value(v);
    return x;
  };
  const auto vec3 = [&](const v1::Vec3& v) {
    google::protobuf::Value x;
    for (double c : {v.x(), v.y(), v.z()}) *x.mutable_list_value()->add_values() = num(c);
    return x;
  };
  f["session"] = str(s.name());
  f["own"].set_bool_value(own);
  f["dimension"] = num(s.facts().dimension());
  f["num_fluid"] = num(static_cast<double>(s.facts().num_fluid()));
  f["num_solid"] = num(static_cast<double>(s.facts().num_solid()));
  f["particle_spacing"] = num(s.facts().particle_spacing());
  f["gravity"] = vec3(s.scene().gravity());
  f["domain_lo"] = vec3(s.scene().domain().lo());
  f["domain_hi"] = vec3(s.scene().domain().hi());
  google::protobuf::Value obstacles;
  for (const v1::SolidBox& b : s.scene().obstacles()) {
    google::protobuf::Value box;
    auto& bf = *box.mutable_struct_value()->mutable_fields();
    bf["lo"] = vec3(b.box().lo());
    bf["hi"] = vec3(b.box().hi());
    *obstacles.mutable_list_value()->add_values() = box;
  }
  obstacles.mutable_list_value();
  f["obstacles"] = obstacles;
  google::protobuf::Value fields;
  fields.mutable_list_value();
  for (const view::ColorField& c : view::color_fields()) {
    const bool have = c.needs == v1::FIELD_UNSPECIFIED ||
                      std::find(fo.request.fields().begin(), fo.request.fields().end(), c.needs) !=
                          fo.request.fields().end();
    if (!have || (c.name == "vz" && s.facts().dimension() < 3)) continue;
    google::protobuf::Value e;
    auto& ef = *e.mutable_struct_value()->mutable_fields();
    ef["name"] = str(c.name);
    ef["unit"] = str(c.unit);
    *fields.mutable_list_value()->add_values() = e;
  }
  f["color_fields"] = fields;
  f["color_by"] = str(color.name);
  f["surface"].set_bool_value(surface);
  if (fixed) {
    google::protobuf::Value r;
    *r.mutable_list_value()->add_values() = num(fixed->lo);
    *r.mutable_list_value()->add_values() = num(fixed->hi);
    f["range"] = r;
  } else {
    f["range"].set_null_value(google::protobuf::NULL_VALUE);
  }
  std::string out;
  (void)google::protobuf::util::MessageToJsonString(info, &out);
  return out;
}

// Sleeps `seconds`, waking early on Ctrl-C.
void nap(const Context& c, double seconds) {
  const auto end = std::chrono::steady_clock::now() + std::chrono::duration<double>(seconds);
  while (!c.interrupted() && std::chrono::steady_clock::now() < end) {
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
}

// The current state as one frame (GetFrame), or the error.
absl::StatusOr<client::DecodedFrame> fetch_frame(Context& c, const std::string& name,
                                                 const v1::FrameRequestOptions& options) {
  auto ctx = c.client->context();
  v1::GetFrameRequest req;
  req.set_name(name);
  *req.mutable_frame() = options;
  auto reader = c.client->stub()->GetFrame(ctx.get(), req);
  client::FrameAssembler assembler;
  v1::GetFrameResponse msg;
  std::optional<client::DecodedFrame> frame;
  while (reader->Read(&msg)) {
    auto f = assembler.add(msg.chunk());
    if (!f.ok()) {
      return absl::DataLossError("bad frame from the server: " + std::string(f.status().message()));
    }
    if (*f) frame = std::move(**f);
  }
  grpc::Status st = reader->Finish();
  if (!st.ok()) return to_absl(c.g, st);
  if (!frame) return absl::DataLossError("the server sent no frame");
  return *std::move(frame);
}

// Whether `address` is this machine's loopback interface only.
bool loopback(const std::string& address) {
  return absl::StartsWith(address, "127.") || address == "localhost" || address == "::1" ||
         address == "[::1]";
}

// 128 random bits as 32 hex digits.
std::string random_token() {
  std::random_device rd;  // the kernel's random source
  std::string out;
  for (int i = 0; i < 4; ++i) absl::StrAppend(&out, absl::Hex(rd(), absl::kZeroPad8));
  return out;
}

int cmd_view(Context& c, const Args& a) {
  if (a.positional.size() != 1) {
    return fail(c.g, kUsage,
                "usage: sphctl view (NAME | SCENE.json) [flags] (see sphctl view --help)");
  }
  const std::string& target = a.positional[0];
  const bool from_scene = absl::EndsWith(target, ".json") || std::filesystem::exists(target);
  FrameOutput fo;
  if (absl::Status st = parse_frame_output(a, false, &fo, "position,velocity,density,pressure");
      !st.ok()) {
    return fail(c.g, kUsage, std::string(st.message()));
  }
  // --surface: the fluid's surface with every frame (the page's "surface" switch too), made
  // with --surface-params; kept apart from the request, which the feed sets per stream.
  const bool surface_at_start = fo.surface.on;
  const v1::SurfaceRequest surface_request = fo.request.surface();
  fo.request.clear_surface();
  fo.surface = SurfaceOutput{};
  auto color = view::find_color_field(a.get("--color-by", "speed"));
  if (!color.ok()) return fail(c.g, kUsage, std::string(color.status().message()));
  std::optional<view::Range> fixed;
  if (a.has("--range")) {
    auto r = view::parse_range(a.get("--range"));
    if (!r.ok()) return fail(c.g, kUsage, std::string(r.status().message()));
    fixed = *r;
  }
  int64_t port = 8080;
  if (a.has("--port") && (!parse_int(a.get("--port"), &port) || port < 0 || port > 65535)) {
    return fail(c.g, kUsage, "--port: must be a port number 0..65535 (0 = any free port)");
  }
  double every = 0, until = 0, max_fps = 60;
  int64_t every_steps = 0;
  if (a.has("--every") && (!parse_double(a.get("--every"), &every) || every <= 0)) {
    return fail(c.g, kUsage, "--every: must be seconds > 0");
  }
  if (a.has("--every-steps") &&
      (!parse_int(a.get("--every-steps"), &every_steps) || every_steps <= 0)) {
    return fail(c.g, kUsage, "--every-steps: must be an integer > 0");
  }
  if (a.has("--every") && a.has("--every-steps")) {
    return fail(c.g, kUsage, "give --every or --every-steps, not both");
  }
  if (!a.has("--every")) every_steps = std::max<int64_t>(every_steps, 1);
  if (a.has("--until") && (!parse_double(a.get("--until"), &until) || until <= 0)) {
    return fail(c.g, kUsage, "--until: must be seconds > 0");
  }
  if (a.has("--fps") && (!parse_double(a.get("--fps"), &max_fps) || max_fps <= 0)) {
    return fail(c.g, kUsage, "--fps: must be frames per second > 0");
  }
  if (a.has("--play") && a.has("--watch")) {
    return fail(c.g, kUsage, "give --play or --watch, not both");
  }
  // What the stream carries: the asked fields, positions, the colour's field, and the solids
  // with their kind (drawn grey).
  auto need = [&](v1::Field f) {
    if (f == v1::FIELD_UNSPECIFIED) return;
    for (int x : fo.request.fields()) {
      if (x == f) return;
    }
    fo.request.add_fields(f);
  };
  need(v1::FIELD_POSITION);
  need(v1::FIELD_KIND);
  need(color->needs);
  fo.request.set_particles(v1::PARTICLE_SET_ALL);
  std::vector<v1::Field> fetched;
  for (int x : fo.request.fields()) fetched.push_back(static_cast<v1::Field>(x));

  ViewFeed feed(*color, fixed, a.has("--play") || (from_scene && !a.has("--watch")),
                surface_at_start);
  // The request of the next stream: with the surface while the page wants it.
  auto request_now = [&] {
    v1::FrameRequestOptions r = fo.request;
    if (feed.want_surface()) *r.mutable_surface() = surface_request;
    return r;
  };
  // The web server first, so a port in use is said before a session is made.
  std::string info_json = "{}";
  std::mutex info_m;
  view::ServerOptions so;
  so.bind = a.get("--bind", "127.0.0.1");
  so.port = static_cast<int>(port);
  // Beyond this machine anyone who reaches the port could watch and steer the session (and
  // through it, sphd with this sphctl's token): the page then needs a random access token.
  if (!loopback(so.bind)) so.token = random_token();
  so.info = [&] {
    std::lock_guard<std::mutex> lock(info_m);
    return info_json;
  };
  so.state = [&] { return feed.state_json(); };
  so.control = [&](const std::string& what) { return feed.control(what, fetched); };
  auto server = view::ViewServer::start(so);
  if (!server.ok()) return fail(c.g, kError, "view: " + std::string(server.status().message()));
  feed.set_server(server->get());

  absl::StatusOr<v1::Session> s =
      from_scene ? create_session(c, target) : fetch_session(c, session_name(target));
  if (!s.ok()) {
    if (c.interrupted()) return fail(c.g, kInterrupted, "interrupted; no session was created");
    return fail(c.g, exit_code_for(s.status()), std::string(s.status().message()));
  }
  const std::string name = s->name();
  {
    std::lock_guard<std::mutex> lock(info_m);
    info_json = view_info_json(*s, from_scene, fo, *color, fixed, surface_at_start);
  }
  const std::string url = (*server)->url();
  if (c.g.json) {
    std::printf("{\"url\":\"%s\",\"session\":\"%s\",\"port\":%d}\n", url.c_str(), name.c_str(),
                (*server)->port());
  } else {
    std::printf("%s\n", url.c_str());
  }
  std::fflush(stdout);
  if (!c.g.quiet) {
    std::fprintf(stderr, "sphctl: %s: the live view is at %s (Ctrl-C to stop%s)\n", name.c_str(),
                 url.c_str(), from_scene && !a.has("--keep") ? " and delete the session" : "");
  }

  // The feed: a stream that steps the session while the page plays, one that watches it while
  // paused; play and pause cancel the one in progress and the loop starts the other.
  int rc = kOk;
  int failures = 0;
  while (!c.interrupted()) {
    const bool play = feed.want_play();
    const bool refetch = feed.take_refetch();
    if (!play && (!feed.has_frame() || refetch)) {
      auto f = fetch_frame(c, name, request_now());
      if (!f.ok()) {
        if (c.interrupted()) break;
        rc = fail(c.g, exit_code_for(f.status()), std::string(f.status().message()));
        break;
      }
      feed.on_frame(*std::move(f), false);
    }
    v1::StreamFramesRequest req;
    req.set_name(name);
    *req.mutable_frame() = request_now();
    req.set_delivery(v1::DELIVERY_LATEST_ONLY);
    if (play) {
      if (every > 0) {
        req.set_every_time(every);
      } else {
        req.set_every_steps(every_steps);
      }
      auto now = fetch_session(c, name);
      if (now.ok() && until > 0 && now->diagnostics().time() < until) {
        req.set_until_time(until);
      } else {
        req.set_max_frames(INT64_MAX);
      }
    } else {
      req.set_watch(true);
    }
    feed.set_status(play ? "stepping" : "watching (paused)");
    auto ctx = c.client->context(0);
    feed.set_call(ctx.get());
    std::optional<CancelOnInterrupt> cancel;
    cancel.emplace(c, ctx.get());
    if (feed.want_play() != play) ctx->TryCancel();  // changed before the call was registered
    auto reader = c.client->stub()->StreamFrames(ctx.get(), req);
    client::FrameAssembler assembler;
    v1::StreamFramesResponse msg;
    std::optional<v1::Diagnosis> diagnosis;
    bool got_frame = false;
    auto last_publish = std::chrono::steady_clock::now() - std::chrono::seconds(1);
    while (reader->Read(&msg)) {
      if (msg.has_diagnosis()) diagnosis = msg.diagnosis();
      if (!msg.has_chunk()) continue;
      auto frame = assembler.add(msg.chunk());
      if (!frame.ok()) {
        ctx->TryCancel();
        rc = fail(c.g, kError,
                  "bad frame from the server: " + std::string(frame.status().message()));
        break;
      }
      if (!*frame) continue;
      got_frame = true;
      feed.on_frame(std::move(**frame), play);
      // At most --fps frames a second are read; the server drops the others (latest-only), so
      // the run does not wait for this reader.
      const double since =
          std::chrono::duration<double>(std::chrono::steady_clock::now() - last_publish).count();
      nap(c, 1.0 / max_fps - since);
      last_publish = std::chrono::steady_clock::now();
    }
    const grpc::Status st = reader->Finish();
    feed.set_call(nullptr);
    cancel.reset();
    if (rc != kOk || c.interrupted()) break;
    if (st.error_code() == grpc::StatusCode::CANCELLED) continue;  // play or pause
    if (diagnosis) {
      feed.stop_playing("diverged: " + diagnosis->message(), true);
      std::fprintf(stderr, "sphctl: %s diverged: %s\n", name.c_str(), diagnosis->message().c_str());
      continue;
    }
    if (st.ok()) {
      if (play) feed.stop_playing(absl::StrFormat("reached t = %g s (--until)", until));
      continue;
    }
    switch (st.error_code()) {
      case grpc::StatusCode::FAILED_PRECONDITION:  // diverged before
      case grpc::StatusCode::INVALID_ARGUMENT:
        feed.stop_playing(describe(c.g, st),
                          st.error_code() == grpc::StatusCode::FAILED_PRECONDITION);
        continue;
      case grpc::StatusCode::NOT_FOUND:
      case grpc::StatusCode::ABORTED:  // deleted while streaming
      case grpc::StatusCode::UNAVAILABLE:
      case grpc::StatusCode::UNAUTHENTICATED:
      case grpc::StatusCode::PERMISSION_DENIED:
        rc = grpc_fail(c, st, name + ": ");
        break;
      default:
        // Anything else is retried a few times before it ends the view.
        if (!got_frame && ++failures >= 5) {
          rc = grpc_fail(c, st, name + ": ");
          break;
        }
        nap(c, 0.2);
        continue;
    }
    break;
  }
  const bool interrupted = c.interrupted();
  server->reset();  // the browsers' connections end here
  if (from_scene && !a.has("--keep")) {
    auto ctx = c.client->context(10.0);
    v1::DeleteSessionRequest req;
    req.set_name(name);
    v1::DeleteSessionResponse resp;
    const grpc::Status st = c.client->stub()->DeleteSession(ctx.get(), req, &resp);
    if (!st.ok() && st.error_code() != grpc::StatusCode::NOT_FOUND) {
      const int code = fail(c.g, kError, "could not delete " + name + ": " + describe(c.g, st));
      if (rc == kOk) rc = code;
    } else if (st.ok() && !c.g.quiet) {
      std::fprintf(stderr, "sphctl: deleted %s\n", name.c_str());
    }
  } else if (from_scene && !c.g.quiet) {
    std::fprintf(stderr, "sphctl: kept %s\n", name.c_str());
  }
  // Ctrl-C (or SIGTERM) is how a view ends: exit 0 unless something went wrong first.
  (void)interrupted;
  return rc;
}

// "sessions/ID" or "ID" -> "ID".
std::string session_id_of(const std::string& name) {
  constexpr std::string_view kPrefix = "sessions/";
  return name.rfind(kPrefix, 0) == 0 ? name.substr(kPrefix.size()) : name;
}

int cmd_checkpoint(Context& c, const Args& a) {
  if (a.positional.size() != 2) return fail(c.g, kUsage, "usage: sphctl checkpoint NAME FILE");
  const std::string name = session_name(a.positional[0]);
  const std::string& path = a.positional[1];
  const bool to_stdout = path == "-";
  // Written beside FILE and renamed over it once complete, so FILE is never a partial file.
  const std::string tmp = path + ".part";
  std::ofstream out;
  if (!to_stdout) {
    out.open(tmp, std::ios::binary | std::ios::trunc);
    if (!out) return fail(c.g, kError, path + ": cannot write: " + std::strerror(errno));
  }
  const auto abandon = [&] {
    if (!to_stdout) {
      out.close();
      std::remove(tmp.c_str());
    }
  };
  auto ctx = c.client->context();
  v1::CheckpointSessionRequest req;
  req.set_name(name);
  auto reader = c.client->stub()->CheckpointSession(ctx.get(), req);
  v1::CheckpointSessionResponse msg;
  int64_t got = 0, total = -1, step = 0;
  double time = 0;
  while (reader->Read(&msg)) {
    if (msg.offset() != got || (total >= 0 && msg.total_bytes() != total)) {
      ctx->TryCancel();
      reader->Finish();
      abandon();
      return fail(c.g, kError,
                  absl::StrFormat("bad checkpoint from the server: a piece at byte %d of %d, "
                                  "expected byte %d",
                                  msg.offset(), msg.total_bytes(), got));
    }
    if (total < 0) {
      total = msg.total_bytes();
      step = msg.step();
      time = msg.time();
    }
    if (to_stdout) {
      std::cout.write(msg.data().data(), static_cast<std::streamsize>(msg.data().size()));
    } else {
      out.write(msg.data().data(), static_cast<std::streamsize>(msg.data().size()));
    }
    got += static_cast<int64_t>(msg.data().size());
  }
  grpc::Status st = reader->Finish();
  if (!st.ok()) {
    abandon();
    return grpc_fail(c, st);
  }
  if (got != total) {
    abandon();
    return fail(c.g, kError,
                absl::StrFormat("bad checkpoint from the server: %d of %d bytes", got, total));
  }
  if (to_stdout) {
    std::cout.flush();
    if (!std::cout) return fail(c.g, kError, "stdout: write failed");
    return kOk;
  }
  out.close();
  if (!out) {
    std::remove(tmp.c_str());
    return fail(c.g, kError, path + ": write failed");
  }
  std::error_code ec;
  std::filesystem::rename(tmp, path, ec);
  if (ec) {
    std::remove(tmp.c_str());
    return fail(c.g, kError, path + ": cannot write: " + ec.message());
  }
  if (c.g.json) {
    std::printf(
        "{\"file\":\"%s\",\"session\":\"%s\",\"bytes\":%ld,\"step\":%ld,"
        "\"time\":%.17g}\n",
        path.c_str(), name.c_str(), static_cast<long>(total), static_cast<long>(step), time);
  } else if (!c.g.quiet) {
    std::printf("%s\n", path.c_str());
    if (interactive(c.g)) {
      std::fprintf(stderr, "%s at step %ld, t = %.6g s: %ld bytes\n", name.c_str(),
                   static_cast<long>(step), time, static_cast<long>(total));
    }
  }
  return kOk;
}

int cmd_restore(Context& c, const Args& a) {
  if (a.positional.empty() || a.positional.size() > 2) {
    return fail(c.g, kUsage, "usage: sphctl restore FILE [NEWNAME]");
  }
  const std::string& path = a.positional[0];
  std::ifstream file;
  std::istream* in = &std::cin;
  if (path != "-") {
    file.open(path, std::ios::binary);
    if (!file) {
      return fail(c.g, kNotFound,
                  path + ": cannot read the checkpoint file: " + std::strerror(errno));
    }
    in = &file;
  }
  auto ctx = c.client->context();
  v1::RestoreSessionResponse resp;
  auto writer = c.client->stub()->RestoreSession(ctx.get(), &resp);
  v1::RestoreSessionRequest msg;
  if (a.positional.size() == 2) msg.set_session_id(session_id_of(a.positional[1]));
  // Pieces of 1 MiB, within any server's receive limit; a refusal (the server judges the
  // header as soon as it has it) ends the upload early.
  constexpr size_t kPiece = 1 << 20;
  std::string piece(kPiece, '\0');
  bool first = true;
  while (true) {
    in->read(piece.data(), static_cast<std::streamsize>(kPiece));
    const std::streamsize n = in->gcount();
    if (n <= 0 && !first) break;
    msg.set_data(piece.data(), static_cast<size_t>(std::max<std::streamsize>(n, 0)));
    if (!writer->Write(msg)) break;
    msg.clear_session_id();
    first = false;
    if (n < static_cast<std::streamsize>(kPiece)) break;
  }
  const bool read_error = in->bad();
  writer->WritesDone();
  grpc::Status st = writer->Finish();
  if (read_error && st.ok()) return fail(c.g, kError, path + ": read failed");
  if (!st.ok()) {
    const std::string prefix =
        st.error_code() == grpc::StatusCode::INVALID_ARGUMENT ? path + ": " : "";
    return grpc_fail(c, st, prefix);
  }
  v1::Session out = resp.session();
  out.clear_scene();
  print_line(c, out, out.name());
  if (interactive(c.g) && !c.g.json) {
    std::fprintf(stderr, "%s continues %s from step %ld (t = %.6g s)\n", out.name().c_str(),
                 out.parent().c_str(), static_cast<long>(out.parent_step()),
                 out.diagnostics().time());
  }
  return kOk;
}

int cmd_save(Context& c, const Args& a) {
  if (a.positional.size() != 1) return fail(c.g, kUsage, "usage: sphctl save NAME");
  auto ctx = c.client->context();
  v1::SaveSessionRequest req;
  req.set_name(session_name(a.positional[0]));
  v1::SaveSessionResponse resp;
  grpc::Status st = c.client->stub()->SaveSession(ctx.get(), req, &resp);
  if (!st.ok()) {
    // No state directory, or the write failed (a full disk, a read-only directory): an error of
    // the server's disk, not a diverged session (5) nor a refused token (7).
    const grpc::StatusCode code = st.error_code();
    if (code == grpc::StatusCode::FAILED_PRECONDITION ||
        code == grpc::StatusCode::PERMISSION_DENIED ||
        code == grpc::StatusCode::RESOURCE_EXHAUSTED) {
      return fail(c.g, kError, req.name() + ": not saved: " + describe(c.g, st));
    }
    return grpc_fail(c, st);
  }
  print_line(c, resp,
             absl::StrFormat("%s: step %d (t = %.6g s) on disk in %s, %d bytes%s", req.name(),
                             resp.step(), resp.time(), resp.path(), resp.bytes(),
                             resp.written() ? absl::StrFormat(", written in %.1f ms",
                                                              1e3 * resp.write_seconds())
                                            : std::string(" (already there)")));
  return kOk;
}

int cmd_fork(Context& c, const Args& a) {
  if (a.positional.empty() || a.positional.size() > 2) {
    return fail(c.g, kUsage, "usage: sphctl fork NAME [NEWNAME]");
  }
  auto ctx = c.client->context();
  v1::ForkSessionRequest req;
  req.set_name(session_name(a.positional[0]));
  if (a.positional.size() == 2) req.set_session_id(session_id_of(a.positional[1]));
  v1::ForkSessionResponse resp;
  grpc::Status st = c.client->stub()->ForkSession(ctx.get(), req, &resp);
  if (!st.ok()) return grpc_fail(c, st);
  v1::Session out = resp.session();
  out.clear_scene();
  print_line(c, out, out.name());
  return kOk;
}

int cmd_snapshot(Context& c, const Args& a) {
  if (a.positional.size() != 1)
    return fail(c.g, kUsage, "usage: sphctl snapshot NAME [--out FILE]");
  FrameOutput fo;
  if (absl::Status st = parse_frame_output(a, true, &fo); !st.ok()) {
    return fail(c.g, kUsage, std::string(st.message()));
  }
  auto s = fetch_session(c, session_name(a.positional[0]));
  if (!s.ok()) return fail(c.g, exit_code_for(s.status()), std::string(s.status().message()));
  auto ctx = c.client->context();
  v1::GetFrameRequest req;
  req.set_name(s->name());
  *req.mutable_frame() = fo.request;
  auto reader = c.client->stub()->GetFrame(ctx.get(), req);
  client::FrameAssembler assembler;
  v1::GetFrameResponse msg;
  std::optional<client::DecodedFrame> frame;
  while (reader->Read(&msg)) {
    auto f = assembler.add(msg.chunk());
    if (!f.ok())
      return fail(c.g, kError, "bad frame from the server: " + std::string(f.status().message()));
    if (*f) frame = std::move(**f);
  }
  grpc::Status st = reader->Finish();
  if (!st.ok()) return grpc_fail(c, st);
  if (!frame) return fail(c.g, kError, "the server sent no frame");
  std::string path = fo.out;
  if (path.empty() || path == "-") {
    if (fo.format != "raw")
      return fail(c.g, kUsage, "snapshot: give --out FILE (or --format raw for stdout)");
    absl::Status ws = client::write_raw(*frame, std::cout);
    return ws.ok() ? kOk : fail(c.g, kError, std::string(ws.message()));
  }
  set_png_up(s->scene(), &fo);
  // With a surface, FILE gets the surface (--surface-only) or the particles and
  // surface_FILE beside it the surface.
  if (fo.surface.on) {
    const std::filesystem::path p(path);
    const std::string surface_path =
        fo.surface.only ? path : (p.parent_path() / ("surface_" + p.filename().string())).string();
    const absl::Status ss = write_surface_file(fo.format, *frame, surface_path);
    if (!ss.ok()) return fail(c.g, exit_code_for(ss), std::string(ss.message()));
  }
  const absl::Status ws =
      fo.surface.only ? absl::OkStatus()
                      : write_frame_file(fo.format, *frame, path, vec(s->scene().domain().lo()),
                                         vec(s->scene().domain().hi()), fo.render);
  if (!ws.ok()) return fail(c.g, exit_code_for(ws), std::string(ws.message()));
  if (c.g.json) {
    std::printf("{\"file\":\"%s\",\"step\":%ld,\"time\":%.17g,\"particles\":%ld}\n", path.c_str(),
                static_cast<long>(frame->header.step()), frame->header.time(),
                static_cast<long>(frame->num_particles));
  } else if (!c.g.quiet) {
    std::printf("%s\n", path.c_str());
  }
  return kOk;
}

}  // namespace
}  // namespace sph::cli

int main(int argc, char** argv) {
  using namespace sph::cli;
  std::vector<std::string> all(argv + 1, argv + argc);
  // Global flags come before the command.
  size_t k = 0;
  std::vector<std::string> global_part;
  while (k < all.size() && all[k].size() > 1 && all[k][0] == '-') {
    global_part.push_back(all[k]);
    auto spec = kGlobalFlags.find(all[k].substr(0, all[k].find('=')));
    if (spec != kGlobalFlags.end() && spec->second && all[k].find('=') == std::string::npos &&
        k + 1 < all.size()) {
      global_part.push_back(all[++k]);
    }
    ++k;
  }
  Args ga;
  Globals g;
  if (absl::Status st = parse_args(global_part, kGlobalFlags, &ga); !st.ok()) {
    std::fprintf(stderr, "sphctl: %s\n%s", std::string(st.message()).c_str(),
                 global_usage().c_str());
    return kUsage;
  }
  if (ga.has("--version")) {
    std::printf("sphctl %s\n", kVersion);
    return kOk;
  }
  // `sphctl help COMMAND` is `sphctl COMMAND --help`.
  if (k + 1 < all.size() && all[k] == "help" && find_command(all[k + 1]) != nullptr) {
    std::printf("%s", command_usage(*find_command(all[k + 1])).c_str());
    return kOk;
  }
  if (ga.has("--help") || ga.has("-h") || k >= all.size() || all[k] == "help") {
    std::printf("%s", global_usage().c_str());
    return (ga.has("--help") || ga.has("-h") || (k < all.size() && all[k] == "help")) ? kOk
                                                                                      : kUsage;
  }
  g.json = ga.has("--json");
  g.quiet = ga.has("-q") || ga.has("--quiet");
  if (const char* env = std::getenv("SPHCTL_SERVER"); env && *env) g.server = env;
  g.server = ga.get("--server", g.server);
  if (const char* env = std::getenv("SPHCTL_TOKEN"); env && *env) g.token = env;
  g.token = ga.get("--token", g.token);
  if (ga.has("--token-file")) {
    std::ifstream f(ga.get("--token-file"));
    if (!f) return fail(g, kUsage, "--token-file: cannot read " + ga.get("--token-file"));
    std::getline(f, g.token);
    while (!g.token.empty() && std::isspace(static_cast<unsigned char>(g.token.back())))
      g.token.pop_back();
  }
  g.tls_ca = ga.get("--tls-ca");
  if (ga.has("--timeout")) {
    // (The string must outlive `end`, which points into it.)
    const std::string timeout = ga.get("--timeout");
    char* end = nullptr;
    g.timeout = std::strtod(timeout.c_str(), &end);
    if (!end || *end || !(g.timeout > 0)) return fail(g, kUsage, "--timeout: must be seconds > 0");
  }
  const std::string command = all[k];
  const CommandDoc* doc = find_command(command);
  if (doc == nullptr) {
    return fail(g, kUsage, "unknown command '" + command + "' (see sphctl --help)");
  }
  const std::vector<std::string> rest(all.begin() + static_cast<std::ptrdiff_t>(k) + 1, all.end());
  if (std::find(rest.begin(), rest.end(), "--help") != rest.end() ||
      std::find(rest.begin(), rest.end(), "-h") != rest.end()) {
    std::printf("%s", command_usage(*doc).c_str());
    return kOk;
  }
  Args a;
  if (absl::Status st = parse_args(rest, flag_spec(*doc), &a); !st.ok()) {
    return fail(
        g, kUsage,
        command + ": " + std::string(st.message()) + " (see sphctl " + command + " --help)");
  }
  if (a.has("--json")) g.json = true;
  if (a.has("-q") || a.has("--quiet")) g.quiet = true;
  // run cleans up after Ctrl-C; the signals are taken before gRPC starts its threads.
  std::optional<Interrupts> interrupts;
  if (command == "run" || command == "view") interrupts.emplace();
  auto client = Client::connect(g);
  if (!client.ok()) return fail(g, kUsage, std::string(client.status().message()));
  Context c{g, *std::move(client), interrupts ? &*interrupts : nullptr};
  if (command == "health") return cmd_health(c, a);
  if (command == "info") return cmd_info(c, a);
  if (command == "create") return cmd_create(c, a);
  if (command == "list") return cmd_list(c, a);
  if (command == "get") return cmd_get(c, a);
  if (command == "step") return cmd_step(c, a);
  if (command == "stream") return cmd_stream(c, a);
  if (command == "snapshot") return cmd_snapshot(c, a);
  if (command == "probes") return cmd_probes(c, a);
  if (command == "reset" || command == "delete") return cmd_simple(c, a, command);
  if (command == "checkpoint") return cmd_checkpoint(c, a);
  if (command == "restore") return cmd_restore(c, a);
  if (command == "fork") return cmd_fork(c, a);
  if (command == "save") return cmd_save(c, a);
  if (command == "view") return cmd_view(c, a);
  return cmd_run(c, a);
}
