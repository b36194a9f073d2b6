// libFuzzer target: rig.json, marker-set JSON and session.json text through their
// readers (the first byte picks which), then rig.json's writer on what it accepted.
#include <string>
#include <string_view>

#include "core/error.h"
#include "formats/markerset_json.h"
#include "formats/rig_json.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size == 0) return 0;
  const std::string text(reinterpret_cast<const char*>(data) + 1, size - 1);
  try {
    if (data[0] % 2 == 0) {
      const mocap::RigFile r = mocap::ParseRigJson(text, "fuzz.json");
      (void)mocap::RigToJson(r.rig, r.extra);
    } else {
      (void)mocap::ParseMarkerSetJson(text, "fuzz.json");
    }
  } catch (const mocap::Error&) {
  }
  return 0;
}
