// Names of the engine's enums, for messages and logs: the names their enum_names() give.
#include "server/engine/diagnostics.h"
#include "server/engine/schema.h"

namespace sph {

// The names are string literals, so their data() is NUL-terminated.
const char* to_string(DtReason r) { return schema::name_of(r).data(); }
const char* to_string(DivergenceCheck c) { return schema::name_of(c).data(); }

}  // namespace sph
