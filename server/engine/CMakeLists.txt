# The WCSPH engine: no gRPC, no protobuf. Scene -> compiled Model -> State, stepped by stages.
add_library(sph_engine
  compile_scene.cc
  cpu_features.cc
  density.cc
  forces.cc
  integrate.cc
  monitor.cc
  names.cc
  neighbor_grid.cc
  neighbor_search.cc
  pressure.cc
  probes.cc
  sampling.cc
  bodies.cc
  sort_particles.cc
  state.cc
  state_memory.cc
  step.cc
  time_step.cc
)
sph_target_defaults(sph_engine)
target_link_libraries(sph_engine
  PUBLIC Eigen3::Eigen OpenMP::OpenMP_CXX absl::status absl::statusor absl::strings
         absl::str_format)
# sqrt in the pair loops compiles to one instruction instead of a checked call: the engine never
# reads errno, and every sqrt argument is a squared distance (>= 0). -fno-trapping-math lets the
# vectoriser turn the pair loops' selects (the kernel's two pieces, the approaching-pair test of
# artificial viscosity) into blends: the engine never reads the floating-point exception flags.
# Neither flag changes a result (no reassociation, no reduced precision).
target_compile_options(sph_engine PRIVATE -fno-math-errno -fno-trapping-math)
