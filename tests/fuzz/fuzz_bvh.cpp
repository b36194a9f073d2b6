// libFuzzer target: the BVH reader, then the writer on whatever it accepted.
#include <string_view>

#include "core/error.h"
#include "formats/bvh.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  try {
    const mocap::BvhFile f = mocap::ParseBvh(std::string_view(reinterpret_cast<const char*>(data), size), "fuzz.bvh");
    if (f.motion.values.size() < 100000) (void)mocap::BvhToString(f.skeleton, f.motion);
  } catch (const mocap::Error&) {
  }
  return 0;
}
