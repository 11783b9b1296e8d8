// Names of the engine's enums, for messages and logs.
#include "server/engine/diagnostics.h"
#include "server/engine/scene.h"

namespace sph {

const char* to_string(KernelKind k) {
  switch (k) {
    case KernelKind::kCubicSpline:
      return "cubic_spline";
    case KernelKind::kWendlandC2:
      return "wendland_c2";
  }
  return "unknown";
}
const char* to_string(EosKind k) {
  switch (k) {
    case EosKind::kTait:
      return "tait";
    case EosKind::kLinear:
      return "linear";
  }
  return "unknown";
}
const char* to_string(ViscosityKind k) {
  switch (k) {
    case ViscosityKind::kNone:
      return "none";
    case ViscosityKind::kLaminar:
      return "laminar";
    case ViscosityKind::kArtificial:
      return "artificial";
  }
  return "unknown";
}
const char* to_string(DensityMethod k) {
  switch (k) {
    case DensityMethod::kSummation:
      return "summation";
    case DensityMethod::kContinuity:
      return "continuity";
  }
  return "unknown";
}
const char* to_string(WallKind k) {
  switch (k) {
    case WallKind::kReflect:
      return "reflect";
    case WallKind::kSolidParticles:
      return "solid_particles";
  }
  return "unknown";
}
const char* to_string(SolidModel k) {
  switch (k) {
    case SolidModel::kRestDensity:
      return "rest_density";
    case SolidModel::kAkinci:
      return "akinci";
  }
  return "unknown";
}
const char* to_string(ProbeKind k) {
  switch (k) {
    case ProbeKind::kUnspecified:
      return "unspecified";
    case ProbeKind::kPressure:
      return "pressure";
    case ProbeKind::kWaterHeight:
      return "water_height";
    case ProbeKind::kFront:
      return "front";
    case ProbeKind::kKineticEnergy:
      return "kinetic_energy";
    case ProbeKind::kMaxDensityError:
      return "max_density_error";
    case ProbeKind::kMeanDensityError:
      return "mean_density_error";
  }
  return "unknown";
}
const char* to_string(DtReason r) {
  switch (r) {
    case DtReason::kFixed:
      return "fixed";
    case DtReason::kAcoustic:
      return "acoustic";
    case DtReason::kForce:
      return "force";
    case DtReason::kViscous:
      return "viscous";
    case DtReason::kCap:
      return "cap";
    case DtReason::kLimit:
      return "limit";
  }
  return "unknown";
}
const char* to_string(DivergenceCheck c) {
  switch (c) {
    case DivergenceCheck::kNone:
      return "none";
    case DivergenceCheck::kNonFinite:
      return "non_finite";
    case DivergenceCheck::kLeftDomain:
      return "left_domain";
    case DivergenceCheck::kCompression:
      return "compression";
    case DivergenceCheck::kTimeStepFloor:
      return "time_step_floor";
  }
  return "unknown";
}

}  // namespace sph
