// CreateSession's scene as it arrives on the wire: a binary sph.v1.Scene (any field values,
// enum values outside their enums, repeated fields of any length), then what the server does
// with it (scene_exercise.h). Seeds: the example scenes in binary (fuzz_seeds).
#include <cstddef>
#include <cstdint>

#include "fuzz/fuzz_check.h"
#include "fuzz/scene_exercise.h"

FUZZ_QUIET_PROTOBUF_LOGS()

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  sph::v1::Scene scene;
  if (!scene.ParseFromArray(data, static_cast<int>(size))) return 0;
  sph::fuzz::exercise_scene(scene);
  return 0;
}
