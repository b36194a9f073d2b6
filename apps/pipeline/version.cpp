// The suite's version string, shared by the CLI and the files it writes.
#include "apps/pipeline/version.h"

namespace mocap {
const char* Version() { return "0.1.0"; }
}  // namespace mocap
