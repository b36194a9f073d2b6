// Marker set files ("mocap-markerset/1", JSON): markers with the segment they ride on
// and their offset in that segment's frame (metres).
#pragma once
#include <string>

#include "core/markerset.h"

namespace mocap {

MarkerSet ReadMarkerSetJson(const std::string& path);
MarkerSet ParseMarkerSetJson(const std::string& text, const std::string& path_for_errors);
std::string MarkerSetToJson(const MarkerSet& ms);
void WriteMarkerSetJson(const std::string& path, const MarkerSet& ms);

}  // namespace mocap
