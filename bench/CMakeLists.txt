find_package(benchmark REQUIRED)
add_executable(sph_engine_bench engine_bench.cc)
sph_target_defaults(sph_engine_bench)
target_link_libraries(sph_engine_bench PRIVATE sph_engine sph_scenes benchmark::benchmark)

add_executable(sph_stream_bench stream_bench.cc)
sph_target_defaults(sph_stream_bench)
target_link_libraries(sph_stream_bench PRIVATE sph_client_core sph_service sph_scenes)
target_compile_definitions(sph_stream_bench PRIVATE SPHD_BINARY="$<TARGET_FILE:sphd>")
add_dependencies(sph_stream_bench sphd)

add_executable(sph_bench sph_bench.cc)
sph_target_defaults(sph_bench)
target_link_libraries(sph_bench PRIVATE sph_engine sph_scenes)
add_dependencies(sph_bench sph_stream_bench)

# The benchmark command itself must keep working: one small scene, one repetition (a smoke test,
# not a timing: the figures are for people, in docs/benchmarks.md).
if(SPH_BUILD_TESTS)
  add_test(NAME sph_bench_smoke
           COMMAND $<TARGET_FILE:sph_bench> --quick --only ref_2d_r0.005 --reps 1 --steps 5)
  set_tests_properties(sph_bench_smoke PROPERTIES LABELS bench TIMEOUT 120
                       PASS_REGULAR_EXPRESSION "RESULT section=reference,scene=ref_2d_r0.005,.*ns_median=[0-9]")
endif()

add_executable(sph_load_bench load_bench.cc)
sph_target_defaults(sph_load_bench)
target_link_libraries(sph_load_bench PRIVATE sph_client_core sph_service sph_scenes)
target_compile_definitions(sph_load_bench PRIVATE SPHD_BINARY="$<TARGET_FILE:sphd>")
add_dependencies(sph_load_bench sphd)
if(SPH_BUILD_TESTS)
  # Load and faults for 8 s: fails on an unintended error, a hang, growing RSS or a bad exit.
  add_test(NAME load_quick COMMAND $<TARGET_FILE:sph_load_bench> --quick)
  set_tests_properties(load_quick PROPERTIES LABELS integration TIMEOUT 180
                       PASS_REGULAR_EXPRESSION "load: PASS")
endif()

# What sphd --state_dir costs stepping: the default interval and a short one against no state dir.
add_executable(sph_durable_bench durable_bench.cc)
sph_target_defaults(sph_durable_bench)
target_link_libraries(sph_durable_bench PRIVATE sph_client_core sph_service sph_scenes)
target_compile_definitions(sph_durable_bench PRIVATE SPHD_BINARY="$<TARGET_FILE:sphd>")
add_dependencies(sph_durable_bench sphd)
if(SPH_BUILD_TESTS)
  # The command must keep working (a smoke test; the figures are in docs/benchmarks.md).
  add_test(NAME durable_bench_smoke COMMAND $<TARGET_FILE:sph_durable_bench> --quick)
  set_tests_properties(durable_bench_smoke PROPERTIES LABELS bench TIMEOUT 120
                       PASS_REGULAR_EXPRESSION "RESULT durable particles=[0-9]+ .*default_saved_step=0")
endif()

# Time per surface mesh for 100k and 1M particles and its share of the step (docs/surfaces.md).
add_executable(sph_surface_bench surface_bench.cc)
sph_target_defaults(sph_surface_bench)
target_link_libraries(sph_surface_bench PRIVATE sph_surface sph_engine sph_scenes)
