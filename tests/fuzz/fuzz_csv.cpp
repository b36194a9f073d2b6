// libFuzzer target: the marker CSV reader, then the writer on whatever it accepted.
#include <string_view>

#include "core/error.h"
#include "formats/markers_csv.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  try {
    const mocap::MarkerTrajectories m =
        mocap::ParseMarkersCsv(std::string_view(reinterpret_cast<const char*>(data), size), "fuzz.csv");
    if (m.points.size() < 100000) (void)mocap::MarkersCsvToString(m);
  } catch (const mocap::Error&) {
  }
  return 0;
}
