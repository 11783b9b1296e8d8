// Scene files: the bytes of a scene JSON file, read as sphctl reads it (the protobuf JSON
// mapping, unknown fields refused), then what the server does with the scene
// (scene_exercise.h). Seeds: scenes/*.json.
#include <google/protobuf/util/json_util.h>

#include <cstddef>
#include <cstdint>
#include <string>

#include "fuzz/fuzz_check.h"
#include "fuzz/scene_exercise.h"

FUZZ_QUIET_PROTOBUF_LOGS()

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string json(reinterpret_cast<const char*>(data), size);
  sph::v1::Scene scene;
  google::protobuf::util::JsonParseOptions options;
  options.ignore_unknown_fields = false;
  if (!google::protobuf::util::JsonStringToMessage(json, &scene, options).ok()) return 0;
  sph::fuzz::exercise_scene(scene);
  return 0;
}
