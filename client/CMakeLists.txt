# Client-side code: depends on the protos only, never on the server.
add_library(sph_client_core frame_decoder.cc json_text.cc probe_samples.cc)
sph_target_defaults(sph_client_core)
target_link_libraries(sph_client_core PUBLIC sph_proto protobuf::libprotobuf absl::status absl::statusor
                                             absl::strings)

add_subdirectory(output)
add_subdirectory(view)

add_executable(sphctl sphctl_main.cc cli.cc surface_output.cc)
sph_target_defaults(sphctl)
target_link_libraries(sphctl PRIVATE sph_client_core sph_client_output sph_view_frame
                                     sph_view_server sph_health_proto
                                     absl::strings absl::str_format)
