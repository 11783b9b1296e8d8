#include "server/app/offline_run.h"

#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <variant>

#include "absl/strings/str_format.h"
#include "server/engine/compile_scene.h"
#include "server/engine/step.h"
#include "spdlog/spdlog.h"

namespace sph {
namespace {

template <int Dim>
absl::Status write_frame(const State<Dim>& s, const std::string& path) {
  std::ofstream f(path);
  if (!f) return absl::PermissionDeniedError("cannot write " + path);
  f << (Dim == 2 ? "id,x,y,vx,vy,rho,p\n" : "id,x,y,z,vx,vy,vz,rho,p\n");
  std::vector<uint32_t> at(s.num_fluid());
  for (size_t k = 0; k < at.size(); ++k) at[s.id[k]] = static_cast<uint32_t>(k);
  char line[256];
  for (size_t i = 0; i < at.size(); ++i) {
    const size_t k = at[i];
    int n = std::snprintf(line, sizeof line, "%zu", i);
    for (int d = 0; d < Dim; ++d) n += std::snprintf(line + n, sizeof line - n, ",%.7g", s.x[k][d]);
    for (int d = 0; d < Dim; ++d) n += std::snprintf(line + n, sizeof line - n, ",%.7g", s.v[k][d]);
    // Density and pressure belong to the positions of the step's start; at t = 0 none exist.
    const double rho = k < s.rho.size() ? s.rho[k] : 0, p = k < s.p.size() ? s.p[k] : 0;
    n += std::snprintf(line + n, sizeof line - n, ",%.7g,%.7g\n", rho, p);
    f.write(line, n);
  }
  if (!f) return absl::DataLossError("failed writing " + path);
  return absl::OkStatus();
}

template <int Dim>
absl::Status run(const Model<Dim>& model, const OfflineRunOptions& o) {
  namespace fs = std::filesystem;
  std::error_code ec;
  fs::create_directories(o.out_dir, ec);
  if (ec) return absl::PermissionDeniedError("cannot create " + o.out_dir + ": " + ec.message());
  std::ofstream diag(fs::path(o.out_dir) / "diagnostics.csv");
  diag << "frame,step,time_s,dt_s,dt_reason,max_speed_m_s,max_density_error,"
          "mean_density_error,kinetic_energy_J,wall_s\n";
  State<Dim> state = make_initial_state(model);
  StepOptions so;
  so.parallel.threads = o.threads;
  spdlog::info(
      "running {}D scene: {} fluid + {} solid particles, h = {} m, c0 = {:.4g} m/s, "
      "first dt = {:.3g} s",
      Dim, model.num_fluid(), model.num_solid(), model.h, model.c0, model.dt_initial);
  for (const std::string& w : model.warnings) spdlog::warn("scene: {}", w);
  const int frames = static_cast<int>(std::floor(o.until / o.every + 1e-9));
  const auto t0 = std::chrono::steady_clock::now();
  double wall = 0;
  for (int k = 0; k <= frames; ++k) {
    if (k > 0) {
      const auto w0 = std::chrono::steady_clock::now();
      step_until(model, &state, k * o.every, so);
      wall += std::chrono::duration<double>(std::chrono::steady_clock::now() - w0).count();
      if (state.diverged()) {
        spdlog::error("diverged: {}", state.diagnosis.message);
        return absl::AbortedError("diverged: " + state.diagnosis.message);
      }
    }
    const std::string name = absl::StrFormat("frame_%05d.csv", k);
    if (absl::Status st = write_frame(state, (fs::path(o.out_dir) / name).string()); !st.ok()) {
      return st;
    }
    const Diagnostics& d = state.last;
    diag << absl::StrFormat("%d,%d,%.9g,%.6g,%s,%.6g,%.6g,%.6g,%.9g,%.4f\n", k, state.step,
                            state.time, d.dt, to_string(d.dt_reason), d.max_speed,
                            d.max_density_error, d.mean_density_error, d.kinetic_energy, wall);
    spdlog::info(
        "frame {}/{}  t = {:.4f} s  steps = {}  max|v| = {:.3g} m/s  "
        "max density error = {:.2f}%",
        k, frames, state.time, state.step, d.max_speed, 100 * d.max_density_error);
  }
  const double total = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  spdlog::info(
      "done: {} steps in {:.2f} s wall ({:.3g} particle-steps/s), frames in {}", state.step, total,
      state.step * static_cast<double>(model.num_fluid()) / std::max(wall, 1e-9), o.out_dir);
  return absl::OkStatus();
}

}  // namespace

absl::Status run_offline(const Scene& scene, const OfflineRunOptions& o) {
  if (!(o.until > 0) || !(o.every > 0)) {
    return absl::InvalidArgumentError("--until and --every must be > 0");
  }
  if (o.threads < 1) return absl::InvalidArgumentError("--threads must be >= 1");
  absl::StatusOr<AnyModel> model = compile_scene(scene);
  if (!model.ok()) return model.status();
  return std::visit([&](const auto& m) { return run(*m, o); }, *model);
}

}  // namespace sph
