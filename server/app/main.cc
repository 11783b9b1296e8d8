// sphd: the simulation server. Today it runs example scenes offline (--example); the gRPC
// listener arrives with the service (issue 3).
#include <cstdio>
#include <string>
#include <thread>

#include "absl/flags/flag.h"
#include "absl/flags/parse.h"
#include "absl/flags/usage.h"
#include "absl/strings/str_join.h"
#include "server/app/offline_run.h"
#include "server/scenes/example_scenes.h"
#include "spdlog/spdlog.h"

ABSL_FLAG(std::string, example, "", "run this example scene offline and write frames");
ABSL_FLAG(double, until, 1.0, "offline run: simulated end time, seconds");
ABSL_FLAG(double, every, 0.05, "offline run: simulated time between frames, seconds");
ABSL_FLAG(std::string, out, "frames", "offline run: folder for the frames");
ABSL_FLAG(int, threads, 0, "OpenMP threads per run (0 = all cores)");
ABSL_FLAG(std::string, log_level, "info", "trace, debug, info, warn, error or off");

int main(int argc, char** argv) {
  absl::SetProgramUsageMessage(
      "WCSPH simulation server.\n\n"
      "  sphd --example NAME [--until S] [--every S] [--out DIR] [--threads N]\n\n"
      "runs an example scene in-process and writes CSV frames to DIR. Examples: " +
      absl::StrJoin(sph::scenes::names(), ", ") + ".");
  absl::ParseCommandLine(argc, argv);
  spdlog::set_level(spdlog::level::from_str(absl::GetFlag(FLAGS_log_level)));

  const std::string example = absl::GetFlag(FLAGS_example);
  if (example.empty()) {
    std::fprintf(stderr, "%s\nsphd: nothing to do: give --example NAME (see --help)\n",
                 absl::ProgramUsageMessage().data());
    return 2;
  }
  absl::StatusOr<sph::Scene> scene = sph::scenes::by_name(example);
  if (!scene.ok()) {
    spdlog::error("{}", std::string(scene.status().message()));
    return 2;
  }
  sph::OfflineRunOptions o;
  o.until = absl::GetFlag(FLAGS_until);
  o.every = absl::GetFlag(FLAGS_every);
  o.out_dir = absl::GetFlag(FLAGS_out);
  o.threads = absl::GetFlag(FLAGS_threads);
  if (o.threads == 0)
    o.threads = static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  const absl::Status st = sph::run_offline(*scene, o);
  if (!st.ok()) {
    spdlog::error("{}", st.ToString());
    return st.code() == absl::StatusCode::kAborted ? 4 : 1;
  }
  return 0;
}
