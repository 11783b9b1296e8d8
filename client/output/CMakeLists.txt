# File output for sphctl: VTK PolyData (.vtp) and collections (.pvd), PLY, CSV, the raw frame
# stream and PNG renders of decoded frames. zlib is public: the tests inflate PNG data with it.
find_package(ZLIB REQUIRED)

add_library(sph_client_output file_sink.cc frame_writers.cc png_render.cc surface_writers.cc)
sph_target_defaults(sph_client_output)
target_link_libraries(sph_client_output
  PUBLIC sph_client_core absl::status absl::statusor absl::strings ZLIB::ZLIB)
