# Conversion between the engine's types and the API's protos, by field name (proto_fields.h):
# the scene and its JSON file format, the engine's reports, the scene's choices.
add_library(sph_convert convert.cc proto_fields.cc)
sph_target_defaults(sph_convert)
target_link_libraries(sph_convert PUBLIC sph_engine sph_proto absl::status absl::statusor
                                         absl::strings)
