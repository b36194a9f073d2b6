// libFuzzer target: a frame's bytes through the PNG chunk check and the decoder.
#include <string_view>

#include "core/error.h"
#include "formats/image_io.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  try {
    const mocap::Image img = mocap::DecodeImage(std::string_view(reinterpret_cast<const char*>(data), size), "fuzz.png");
    (void)img;
  } catch (const mocap::Error&) {
  }
  return 0;
}
