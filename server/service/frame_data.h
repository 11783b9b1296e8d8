// A snapshot of a session's particles, taken under the session's lock and encoded afterwards
// (frame_encoder.h) without it. Holds only the fields some reader asked for.
#pragma once

#include <array>
#include <cstdint>
#include <vector>

#include "sph/v1/simulation_service.pb.h"

namespace sph::service {

struct FrameData {
  int dimension = 2;
  int64_t step = 0;
  double time = 0;                    // s
  int64_t num_particles = 0;          // rows in every array below
  int64_t num_fluid = 0;              // the first num_fluid rows are fluid, the rest solid
  std::array<double, 3> domain_lo{};  // m; the box ENCODING_QUANTIZED16 spans
  std::array<double, 3> domain_hi{};
  double spacing = 0;  // the scene's particle spacing, m (for surfaces)
  // Row-major per particle, in id order (fluid first, then solids when asked for). Empty
  // when not requested.
  std::vector<double> position;  // num_particles * dimension, m
  std::vector<double> velocity;  // num_particles * dimension, m/s
  std::vector<double> density;   // num_particles, kg/m^3
  std::vector<double> pressure;  // num_particles, Pa
  std::vector<uint8_t> kind;     // num_particles: 0 fluid, 1 solid
  std::vector<uint32_t> id;      // num_particles
  v1::Diagnostics diagnostics;
  v1::ProbeSamples probes;  // the probe samples this frame carries (empty without probes)
  std::vector<v1::BodyPose> bodies;  // scenes with bodies: each one's pose, in scene order
};

}  // namespace sph::service
