// libFuzzer target: the C3D reader, then the writer on whatever it accepted.
#include <string_view>

#include "core/error.h"
#include "formats/c3d.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  try {
    const mocap::C3dFile f = mocap::ParseC3d(std::string_view(reinterpret_cast<const char*>(data), size), "fuzz.c3d");
    mocap::C3dWriteOptions o;
    o.analog = &f.analog;
    if (f.markers.points.size() + f.analog.values.size() < 100000 && f.markers.fps > 0)
      (void)mocap::C3dToBytes(f.markers, o);
  } catch (const mocap::Error&) {
  }
  return 0;
}
