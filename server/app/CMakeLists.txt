add_library(sph_offline offline_run.cc)
sph_target_defaults(sph_offline)
target_link_libraries(sph_offline PUBLIC sph_engine PRIVATE spdlog::spdlog)

add_library(sph_server server.cc reflection_service.cc)
sph_target_defaults(sph_server)
target_link_libraries(sph_server PUBLIC sph_service PRIVATE sph_health_proto sph_reflection_proto
                                                            spdlog::spdlog)

add_executable(sphd sphd_main.cc)
sph_target_defaults(sphd)
target_link_libraries(sphd PRIVATE sph_server sph_offline sph_scenes spdlog::spdlog absl::flags
                                   absl::flags_parse absl::flags_usage)
