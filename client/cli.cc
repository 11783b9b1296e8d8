#include "client/cli.h"

#include <pthread.h>
#include <signal.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <sstream>
#include <thread>

#include "absl/strings/match.h"
#include "client/json_text.h"
#include "google/protobuf/util/json_util.h"

namespace sph::cli {
namespace {

double now_seconds() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

std::string json_escape(const std::string& s) {
  std::string out;
  for (char c : s) {
    switch (c) {
      case '"':
        out += "\\\"";
        break;
      case '\\':
        out += "\\\\";
        break;
      case '\n':
        out += "\\n";
        break;
      case '\t':
        out += "\\t";
        break;
      default:
        if (static_cast<unsigned char>(c) < 0x20) {
          char buf[8];
          std::snprintf(buf, sizeof buf, "\\u%04x", c);
          out += buf;
        } else {
          out += c;
        }
    }
  }
  return out;
}

}  // namespace

std::string Args::get(const std::string& name, const std::string& fallback) const {
  auto it = flags.find(name);
  return it == flags.end() ? fallback : it->second;
}

absl::Status parse_args(const std::vector<std::string>& argv, const FlagSpec& spec, Args* out) {
  for (size_t i = 0; i < argv.size(); ++i) {
    const std::string& a = argv[i];
    if (a.size() > 1 && a[0] == '-' && a != "-") {
      std::string name = a, value;
      bool inline_value = false;
      if (const size_t eq = a.find('='); eq != std::string::npos) {
        name = a.substr(0, eq);
        value = a.substr(eq + 1);
        inline_value = true;
      }
      auto it = spec.find(name);
      if (it == spec.end()) return absl::InvalidArgumentError("unknown flag " + name);
      if (it->second) {
        if (!inline_value) {
          if (i + 1 >= argv.size()) return absl::InvalidArgumentError(name + " needs a value");
          value = argv[++i];
        }
      } else {
        if (inline_value) return absl::InvalidArgumentError(name + " takes no value");
        value = "true";
      }
      out->flags[name] = value;
    } else {
      out->positional.push_back(a);
    }
  }
  return absl::OkStatus();
}

absl::StatusOr<std::unique_ptr<Client>> Client::connect(const Globals& g) {
  auto c = std::make_unique<Client>();
  c->g_ = g;
  std::shared_ptr<grpc::ChannelCredentials> creds = grpc::InsecureChannelCredentials();
  if (!g.tls_ca.empty()) {
    auto pem = read_file(g.tls_ca, "the CA certificate");
    if (!pem.ok())
      return absl::InvalidArgumentError("--tls-ca: " + std::string(pem.status().message()));
    grpc::SslCredentialsOptions ssl;
    ssl.pem_root_certs = *pem;
    creds = grpc::SslCredentials(ssl);
  }
  c->channel_ = grpc::CreateChannel(g.server, creds);
  c->stub_ = v1::SimulationService::NewStub(c->channel_);
  return c;
}

std::unique_ptr<grpc::ClientContext> Client::context(double timeout_override) const {
  auto ctx = std::make_unique<grpc::ClientContext>();
  if (!g_.token.empty()) ctx->AddMetadata("authorization", "Bearer " + g_.token);
  const double t = timeout_override >= 0 ? timeout_override : g_.timeout;
  if (t > 0) {
    ctx->set_deadline(std::chrono::system_clock::now() +
                      std::chrono::milliseconds(static_cast<int64_t>(1000 * t)));
  }
  return ctx;
}

int exit_code_for(const grpc::Status& st) {
  switch (st.error_code()) {
    case grpc::StatusCode::OK:
      return kOk;
    case grpc::StatusCode::NOT_FOUND:
      return kNotFound;
    case grpc::StatusCode::INVALID_ARGUMENT:
    case grpc::StatusCode::OUT_OF_RANGE:
      return kInvalid;
    case grpc::StatusCode::FAILED_PRECONDITION:
      return kDiverged;
    case grpc::StatusCode::UNAVAILABLE:
    case grpc::StatusCode::DEADLINE_EXCEEDED:
      return kUnavailable;
    case grpc::StatusCode::UNAUTHENTICATED:
    case grpc::StatusCode::PERMISSION_DENIED:
      return kUnauthenticated;
    default:
      return kError;
  }
}

int exit_code_for(const absl::Status& st) {
  return exit_code_for(
      grpc::Status(static_cast<grpc::StatusCode>(st.code()), std::string(st.message())));
}

std::string describe(const Globals& g, const grpc::Status& st) {
  const std::string& m = st.error_message();
  if (st.error_code() != grpc::StatusCode::UNAVAILABLE) return m;
  // gRPC's text ends with the system's reason ("...: Connection refused").
  const size_t colon = m.rfind(": ");
  const std::string reason = colon == std::string::npos ? m : m.substr(colon + 2);
  if (absl::StrContains(m, "DNS resolution failed") || absl::StrContains(m, "C-ares")) {
    return "cannot resolve the host of " + g.server + " (" + reason +
           "): give sphd's address with --server HOST:PORT (or $SPHCTL_SERVER)";
  }
  if (absl::StrContains(m, "failed to connect to all addresses") ||
      absl::StrContains(m, "Connection refused")) {
    std::string hint = "is sphd running there? start it (sphd --listen " + g.server +
                       ") or give its address with --server HOST:PORT (or $SPHCTL_SERVER)";
    if (g.tls_ca.empty() && absl::StrContains(m, "Socket closed")) {
      hint = "a server that serves TLS needs --tls-ca PEM";
    }
    return "cannot reach sphd at " + g.server + " (" + reason + "): " + hint;
  }
  return m;
}

absl::Status to_absl(const Globals& g, const grpc::Status& st) {
  if (st.ok()) return absl::OkStatus();
  return absl::Status(static_cast<absl::StatusCode>(st.error_code()), describe(g, st));
}

absl::StatusOr<std::string> read_file(const std::string& path, const std::string& what) {
  std::FILE* f = std::fopen(path.c_str(), "rb");
  if (f == nullptr) {
    return absl::NotFoundError(path + ": cannot read " + what + ": " + std::strerror(errno));
  }
  std::string text;
  char buf[1 << 16];
  size_t n;
  while ((n = std::fread(buf, 1, sizeof buf, f)) > 0) text.append(buf, n);
  const int err = std::ferror(f) ? errno : 0;
  std::fclose(f);
  if (err != 0)
    return absl::NotFoundError(path + ": cannot read " + what + ": " + std::strerror(err));
  return text;
}

std::string session_name(const std::string& arg) {
  constexpr std::string_view kPrefix = "sessions/";
  return arg.rfind(kPrefix, 0) == 0 ? arg : std::string(kPrefix) + arg;
}

Interrupts::Interrupts() {
  sigset_t set;
  sigemptyset(&set);
  sigaddset(&set, SIGINT);
  sigaddset(&set, SIGTERM);
  pthread_sigmask(SIG_BLOCK, &set, nullptr);
  // The thread lives as long as the process (it only ever waits or cancels).
  std::thread([state = state_, set] {
    int sig = 0;
    sigwait(&set, &sig);
    {
      std::lock_guard lock(state->m);
      state->fired = true;
      if (state->call != nullptr) state->call->TryCancel();
    }
    sigwait(&set, &sig);
    std::_Exit(kInterrupted);
  }).detach();
}

void Interrupts::set_call(grpc::ClientContext* ctx) {
  std::lock_guard lock(state_->m);
  state_->call = ctx;
  if (ctx != nullptr && state_->fired) ctx->TryCancel();
}

int fail(const Globals& g, int code, const std::string& message) {
  if (g.json) {
    std::fprintf(stderr, "{\"error\":{\"exit_code\":%d,\"message\":\"%s\"}}\n", code,
                 json_escape(message).c_str());
  } else {
    std::fprintf(stderr, "sphctl: %s\n", message.c_str());
  }
  return code;
}

std::string to_json_line(const google::protobuf::Message& m) {
  std::string out;
  google::protobuf::util::JsonPrintOptions o;
  o.preserve_proto_field_names = true;
  o.always_print_primitive_fields = true;
  (void)google::protobuf::util::MessageToJsonString(m, &out, o);
  // Integers are numbers in every line sphctl writes; the JSON mapping's int64 strings too.
  return client::int64_fields_as_numbers(out, m.GetDescriptor());
}

Progress::Progress(const Globals& g, double t_end, std::string unit)
    : on_(!g.quiet && ::isatty(2)),
      t_end_(t_end),
      wall_start_(now_seconds()),
      unit_(std::move(unit)) {}

Progress::~Progress() {
  if (on_) std::fprintf(stderr, "\n");
}

void Progress::update(double t, int64_t frames, int64_t steps) {
  if (!on_) return;
  if (t_start_ < 0) {
    t_start_ = t;
    steps_start_ = steps;
  }
  const double wall = now_seconds() - wall_start_;
  const double done =
      t_end_ > t_start_ ? std::clamp((t - t_start_) / (t_end_ - t_start_), 0.0, 1.0) : 0.0;
  const double sps = wall > 0 ? (steps - steps_start_) / wall : 0;
  const double left = done > 0 ? wall * (1 - done) / done : 0;
  const int width = 30;
  std::string bar(static_cast<size_t>(done * width), '#');
  bar.resize(width, '.');
  std::fprintf(stderr, "\r[%s] %s%.4g / %.4g %s  frames %ld  %.0f steps/s  %.0f s left   ",
               bar.c_str(), unit_ == "s" ? "t = " : "", t, t_end_, unit_.c_str(),
               static_cast<long>(frames), sps, left);
  std::fflush(stderr);
}

int64_t first_frame_on_grid(double origin, double every_time, double time) {
  const double k = std::ceil((time - origin) / every_time - 1e-6);
  return k > 0 ? static_cast<int64_t>(k) : 0;
}

int64_t first_frame_on_step_grid(int64_t origin, int64_t every_steps, int64_t step) {
  return step > origin ? (step - origin + every_steps - 1) / every_steps : 0;
}

}  // namespace sph::cli
