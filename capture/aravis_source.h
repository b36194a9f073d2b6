// GigE Vision and USB3 Vision cameras through Aravis 0.8.
#pragma once
#include <memory>
#include <string>
#include <vector>

#include "capture/source.h"

namespace mocap::capture {

// Cameras Aravis discovers (GigE Vision broadcast discovery on every IPv4 interface,
// loopback included, and USB3 Vision enumeration). Throws nothing; errors go to notes.
std::vector<CameraInfo> ListAravisCameras(std::vector<std::string>* notes = nullptr);

// Opens an Aravis device by its id ("Vendor-Model-Serial"), serial-derived id, or IP
// address; throws Error when Aravis cannot open it.
std::unique_ptr<CameraSource> OpenAravisCamera(const std::string& device_id);

// Converts an image buffer of a GenICam pixel format (Mono8, Mono10/12/14/16 unpacked
// little-endian) to an Image; throws Error for formats the suite does not record.
Image ConvertGenicamBuffer(const uint8_t* data, size_t size, int width, int height,
                           uint32_t pfnc_format);
// The same into `out`, reusing its buffer when it is large enough.
void ConvertGenicamBuffer(const uint8_t* data, size_t size, int width, int height,
                          uint32_t pfnc_format, Image* out);

}  // namespace mocap::capture
