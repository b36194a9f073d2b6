// Reading and writing grayscale frames (PNG, PGM; 8 or 16 bits).
#pragma once
#include <string>

#include "core/image.h"

namespace mocap {

Image ReadImage(const std::string& path);  // throws Error naming the file
// Writes atomically; the format follows the extension (.png or .pgm).
// png_compression 0..9 (1 is fast and still lossless).
void WriteImage(const std::string& path, const Image& img, int png_compression = 1);

}  // namespace mocap
