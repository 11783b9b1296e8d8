# libFuzzer targets (SPH_FUZZ=ON, clang), each a <name>.cc defining LLVMFuzzerTestOneInput, and
# fuzz_seeds, which writes their seed corpora. Built with the sanitizers of SPH_SANITIZE
# (address,undefined in CI). docs/hardening.md has the commands; .ci/hardening.sh runs them.
add_library(sph_fuzz_scene scene_exercise.cc)
sph_target_defaults(sph_fuzz_scene)
target_link_libraries(sph_fuzz_scene PUBLIC sph_service sph_client_core)

# sph_add_fuzzer(NAME LIBS...): the fuzzer, and a CTest test that replays its regression inputs
# (fuzz/regressions/NAME/, every crasher found so far) once each.
function(sph_add_fuzzer name)
  add_executable(${name} ${name}.cc)
  sph_target_defaults(${name})
  target_link_libraries(${name} PRIVATE ${ARGN})
  target_link_options(${name} PRIVATE -fsanitize=fuzzer)
  set_target_properties(${name} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/fuzz)
  set(regressions ${CMAKE_CURRENT_SOURCE_DIR}/regressions/${name})
  if(EXISTS ${regressions})
    add_test(NAME ${name}_regressions COMMAND ${name} -runs=0 ${regressions})
    set_tests_properties(${name}_regressions PROPERTIES LABELS "fuzz" TIMEOUT 300)
  endif()
endfunction()

sph_add_fuzzer(scene_json_fuzzer sph_fuzz_scene)
sph_add_fuzzer(scene_proto_fuzzer sph_fuzz_scene)
sph_add_fuzzer(frame_stream_fuzzer sph_client_output)
sph_add_fuzzer(frame_encode_fuzzer sph_service sph_client_core)
sph_add_fuzzer(raw_stream_fuzzer sph_client_output)
sph_add_fuzzer(frame_writers_fuzzer sph_client_output)
sph_add_fuzzer(probe_samples_fuzzer sph_client_core)
sph_add_fuzzer(checkpoint_fuzzer sph_service)

add_executable(fuzz_seeds make_seeds.cc)
sph_target_defaults(fuzz_seeds)
target_link_libraries(fuzz_seeds PRIVATE sph_fuzz_scene sph_client_output)
set_target_properties(fuzz_seeds PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/fuzz)
