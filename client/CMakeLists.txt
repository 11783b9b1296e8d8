# Client-side code: depends on the protos only, never on the server.
add_library(sph_client_core frame_decoder.cc)
sph_target_defaults(sph_client_core)
target_link_libraries(sph_client_core PUBLIC sph_proto absl::status absl::statusor)

add_executable(sphctl main.cc)
sph_target_defaults(sphctl)
