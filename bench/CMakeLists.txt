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
