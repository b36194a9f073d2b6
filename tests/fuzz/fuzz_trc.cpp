// libFuzzer target: the TRC reader, then the writer on whatever it accepted.
#include <string_view>

#include "core/error.h"
#include "formats/trc.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  try {
    const mocap::MarkerTrajectories m = mocap::ParseTrc(std::string_view(reinterpret_cast<const char*>(data), size), "fuzz.trc");
    if (m.points.size() < 100000) (void)mocap::TrcToString(m, "fuzz.trc");
  } catch (const mocap::Error&) {
  }
  return 0;
}
