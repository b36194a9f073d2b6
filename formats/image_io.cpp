// Frame I/O through OpenCV's codecs.
#include "formats/image_io.h"

#include <filesystem>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <cstring>

#include "core/error.h"
#include "core/fileio.h"

namespace mocap {

Image ReadImage(const std::string& path) {
  cv::Mat m;
  try {
    m = cv::imread(path, cv::IMREAD_UNCHANGED);
  } catch (const cv::Exception& e) {
    throw Error(path + ": cannot decode image: " + e.what());
  }
  if (m.empty()) {
    std::error_code ec;
    if (std::filesystem::is_directory(path, ec)) throw Error(path + ": is a folder, not an image");
    if (!std::filesystem::exists(path, ec)) throw Error(path + ": image not found");
    throw Error(path + ": cannot read image (not a PNG, PGM or JPEG file, or damaged)");
  }
  if (m.channels() == 3) cv::cvtColor(m, m, cv::COLOR_BGR2GRAY);
  else if (m.channels() == 4) cv::cvtColor(m, m, cv::COLOR_BGRA2GRAY);
  if (m.depth() != CV_8U && m.depth() != CV_16U)
    throw Error(path + ": unsupported pixel depth (8- or 16-bit grayscale expected)");
  Image img(m.cols, m.rows, m.depth() == CV_8U ? 8 : 16);
  const size_t row_bytes = size_t(m.cols) * img.bytes_per_pixel();
  for (int y = 0; y < m.rows; ++y) std::memcpy(img.data.data() + y * row_bytes, m.ptr(y), row_bytes);
  return img;
}

void WriteImage(const std::string& path, const Image& img, int png_compression) {
  const cv::Mat m(img.height, img.width, img.bits == 8 ? CV_8UC1 : CV_16UC1,
                  const_cast<uint8_t*>(img.data.data()));
  const bool png = path.size() >= 4 && path.compare(path.size() - 4, 4, ".png") == 0;
  std::vector<uchar> buf;
  std::vector<int> params;
  if (png) params = {cv::IMWRITE_PNG_COMPRESSION, png_compression};
  if (!cv::imencode(png ? ".png" : ".pgm", m, buf, params))
    throw Error(path + ": cannot encode image");
  WriteFileAtomic(path, std::string_view(reinterpret_cast<const char*>(buf.data()), buf.size()));
}

}  // namespace mocap
