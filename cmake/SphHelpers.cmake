# Shared build settings and the one helper that declares a test.

# Warnings and optimisation flags for the project's own targets (not directory-wide).
function(sph_target_defaults target)
  target_compile_options(${target} PRIVATE -Wall -Wextra -Wno-unknown-pragmas)
  if(SPH_ARCH)
    target_compile_options(${target} PRIVATE -march=${SPH_ARCH})
  endif()
  target_include_directories(${target} PUBLIC ${PROJECT_SOURCE_DIR})
  # Sanitizers: compiled into every project target, linked into whatever uses them. UB aborts
  # instead of printing and going on, so a test or fuzzer fails on it.
  if(SPH_SANITIZE)
    target_compile_options(${target} PRIVATE -fsanitize=${SPH_SANITIZE} -fno-sanitize-recover=all
                                             -fno-omit-frame-pointer -g)
    target_link_options(${target} PUBLIC -fsanitize=${SPH_SANITIZE})
  endif()
  # Coverage feedback for libFuzzer in the code under test; fuzz/ links the fuzzer runtime.
  if(SPH_FUZZ)
    target_compile_options(${target} PRIVATE -fsanitize=fuzzer-no-link)
  endif()
endfunction()

# sph_add_test(NAME SOURCES... [LIBS ...] [LABELS ...] [TIMEOUT s])
# One GoogleTest executable, registered with CTest test by test.
function(sph_add_test name)
  cmake_parse_arguments(ARG "" "TIMEOUT" "SOURCES;LIBS;LABELS" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  sph_target_defaults(${name})
  target_link_libraries(${name} PRIVATE ${ARG_LIBS} GTest::gtest GTest::gtest_main)
  set_target_properties(${name} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/tests)
  if(NOT ARG_TIMEOUT)
    set(ARG_TIMEOUT 600)
  endif()
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60
                       PROPERTIES TIMEOUT ${ARG_TIMEOUT} LABELS "${ARG_LABELS}")
endfunction()
