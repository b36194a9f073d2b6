// A grayscale image of 8 or 16 bits per pixel, row-major, tightly packed.
// Core keeps its own type so that no module below formats needs OpenCV.
#pragma once
#include <cstdint>
#include <vector>

namespace mocap {

struct Image {
  int width = 0;
  int height = 0;
  int bits = 8;  // 8 or 16
  std::vector<uint8_t> data;

  Image() = default;
  Image(int w, int h, int b = 8) : width(w), height(h), bits(b), data(size_t(w) * h * (b / 8), 0) {}
  bool empty() const { return data.empty(); }
  int bytes_per_pixel() const { return bits / 8; }
  uint8_t* row8(int y) { return data.data() + size_t(y) * width; }
  const uint8_t* row8(int y) const { return data.data() + size_t(y) * width; }
  uint16_t* row16(int y) { return reinterpret_cast<uint16_t*>(data.data()) + size_t(y) * width; }
  const uint16_t* row16(int y) const {
    return reinterpret_cast<const uint16_t*>(data.data()) + size_t(y) * width;
  }
};

}  // namespace mocap
