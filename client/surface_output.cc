#include "client/surface_output.h"

#include <cstdlib>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_split.h"
#include "client/output/surface_writers.h"

namespace sph::cli {
namespace {

bool parse_double(const std::string& s, double* out) {
  char* end = nullptr;
  *out = std::strtod(s.c_str(), &end);
  return !s.empty() && end && *end == '\0';
}

}  // namespace

absl::Status parse_surface_output(const Args& a, const std::string& format,
                                  v1::FrameRequestOptions* request, SurfaceOutput* out) {
  out->only = a.has("--surface-only") || format == "obj";
  out->on = out->only || a.has("--surface") || a.has("--surface-params");
  if (!out->on) return absl::OkStatus();
  if (format != "vtp" && format != "ply" && format != "obj") {
    return absl::InvalidArgumentError("--surface: surfaces are written as vtp, ply or obj, not " +
                                      format);
  }
  v1::SurfaceRequest* s = request->mutable_surface();
  for (const auto& item : absl::StrSplit(a.get("--surface-params", ""), ',', absl::SkipEmpty())) {
    const std::vector<std::string> kv = absl::StrSplit(item, absl::MaxSplits('=', 1));
    double v = 0;
    if (kv.size() != 2 || !parse_double(kv[1], &v)) {
      return absl::InvalidArgumentError(
          absl::StrCat("--surface-params: '", item,
                       "' is not NAME=NUMBER (voxel, radius, closing, smoothing, "
                       "adaptivity)"));
    }
    if (kv[0] == "voxel") {
      s->set_voxel_factor(v);
    } else if (kv[0] == "radius") {
      s->set_radius_factor(v);
    } else if (kv[0] == "closing") {
      s->set_closing_factor(v);
    } else if (kv[0] == "smoothing") {
      if (v != static_cast<int>(v)) {
        return absl::InvalidArgumentError(
            absl::StrCat("--surface-params: smoothing must be a whole number, got ", kv[1]));
      }
      s->set_smoothing_iterations(static_cast<int>(v));
    } else if (kv[0] == "adaptivity") {
      s->set_adaptivity(v);
    } else {
      return absl::InvalidArgumentError(
          absl::StrCat("--surface-params: unknown parameter '", kv[0],
                       "' (voxel, radius, closing, smoothing, adaptivity)"));
    }
  }
  if (out->only) {
    s->set_omit_particles(true);
    request->clear_fields();
  }
  return absl::OkStatus();
}

absl::Status write_surface_file(const std::string& format, const client::DecodedFrame& frame,
                                const std::string& path) {
  if (format == "vtp") return client::write_surface_vtp(frame, path);
  if (format == "ply") return client::write_surface_ply(frame, path);
  if (format == "obj") return client::write_surface_obj(frame, path);
  return absl::InvalidArgumentError("--surface: cannot write a surface as " + format);
}

}  // namespace sph::cli
