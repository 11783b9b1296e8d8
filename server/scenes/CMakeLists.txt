add_library(sph_scenes example_scenes.cc)
sph_target_defaults(sph_scenes)
target_link_libraries(sph_scenes PUBLIC sph_engine absl::statusor absl::strings)
