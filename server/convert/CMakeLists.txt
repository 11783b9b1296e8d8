# Conversion between the engine's types and the API's protos, by field name (proto_fields.h):
# the scene and its JSON file format, the engine's reports, the scene's choices.
add_library(sph_convert convert.cc proto_fields.cc)
sph_target_defaults(sph_convert)
target_link_libraries(sph_convert PUBLIC sph_engine sph_proto absl::status absl::statusor
                                         absl::strings)

# The scene field reference, docs/scene_reference.md (tests/convert checks it is up to date).
add_executable(sph_scene_reference scene_reference.cc)
sph_target_defaults(sph_scene_reference)
target_link_libraries(sph_scene_reference PRIVATE sph_convert)
