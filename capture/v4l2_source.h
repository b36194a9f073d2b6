// V4L2 cameras (webcams, USB and CSI cameras) through libv4l2, with mmap streaming, and
// the conversion of the pixel formats such cameras deliver to grayscale frames.
#pragma once
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "capture/source.h"

namespace mocap::capture {

// /dev/video* nodes that can capture video by streaming. Errors go to notes.
std::vector<CameraInfo> ListV4l2Cameras(std::vector<std::string>* notes = nullptr);

// Opens a V4L2 device node; throws Error saying what is wrong (no such device, not a
// capture device, busy, no permission).
std::unique_ptr<CameraSource> OpenV4l2Camera(const std::string& device);

// One captured buffer to a grayscale Image. `fourcc` is a V4L2_PIX_FMT_*; supported:
// GREY, Y16 (little-endian), Y10, Y12 (16-bit containers), YUYV, YVYU, UYVY, NV12, NV21,
// YUV420/YVU420 (the luma plane), RGB24, BGR24 (luma, BT.601) and MJPEG. `bytesperline`
// 0 means tightly packed. Throws Error when the buffer is too short or the format unknown.
Image ConvertV4l2Buffer(const uint8_t* data, size_t size, int width, int height,
                        uint32_t fourcc, int bytesperline = 0);

// "YUYV" from the fourcc code.
std::string FourccName(uint32_t fourcc);

}  // namespace mocap::capture
