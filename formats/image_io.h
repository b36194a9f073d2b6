// Reading and writing grayscale frames (PNG, PGM; 8 or 16 bits).
#pragma once
#include <string>
#include <string_view>

#include "core/image.h"

namespace mocap {

Image ReadImage(const std::string& path);  // throws Error naming the file
// The same from the file's bytes. A PNG's chunks are checked first (lengths, CRCs, the
// IHDR size), so that a cut-short or damaged file is an error at its byte.
Image DecodeImage(std::string_view bytes, const std::string& path_for_errors);
// Writes atomically; the format follows the extension (.png or .pgm).
// png_compression 0..9 (1 is fast and still lossless).
void WriteImage(const std::string& path, const Image& img, int png_compression = 1);

}  // namespace mocap
