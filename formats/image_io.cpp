// Frame I/O through OpenCV's codecs.
#include "formats/image_io.h"

#include <filesystem>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <cctype>
#include <cstring>
#include <string_view>

#include <zlib.h>

#include "core/error.h"
#include "core/fileio.h"

namespace mocap {

namespace {

uint32_t BigEndian32(const unsigned char* p) {
  return uint32_t(p[0]) << 24 | uint32_t(p[1]) << 16 | uint32_t(p[2]) << 8 | p[3];
}

// Walks a PNG's chunks and checks each one's length and CRC before the decoder sees the
// file, so that a truncated or damaged frame is an error at its byte (the decoder would
// print its own complaint and say only that it failed), and an image whose header
// claims more pixels than the decoder allows is refused by its size.
void CheckPng(std::string_view b, const std::string& path) {
  constexpr size_t kSignature = 8;
  size_t at = kSignature;
  bool header = false;
  while (true) {
    if (at + 8 > b.size())
      throw Error(AtByte(path, static_cast<long long>(at)) + "PNG cut short: the file ends before its IEND chunk");
    const auto* p = reinterpret_cast<const unsigned char*>(b.data() + at);
    const uint32_t len = BigEndian32(p);
    const std::string type(b.substr(at + 4, 4));
    if (len > 0x7fffffffu) throw Error(AtByte(path, static_cast<long long>(at)) + "PNG chunk length out of range");
    if (size_t(len) + 12 > b.size() - at)
      throw Error(AtByte(path, static_cast<long long>(at)) + "PNG chunk '" + type + "' cut short: it needs " +
                  std::to_string(len + 12) + " bytes, the file holds " + std::to_string(b.size() - at) + " more");
    const uLong crc = crc32(crc32(0L, Z_NULL, 0), p + 4, uInt(len + 4));
    if (crc != BigEndian32(p + 8 + len))
      throw Error(AtByte(path, static_cast<long long>(at)) + "PNG chunk '" + type + "' fails its checksum (damaged)");
    if (!header) {
      if (type != "IHDR" || len < 8) throw Error(AtByte(path, static_cast<long long>(at)) + "PNG does not start with its IHDR chunk");
      const uint64_t w = BigEndian32(p + 8), h = BigEndian32(p + 12);
      if (w == 0 || h == 0 || w * h > (uint64_t(1) << 30))
        throw Error(AtByte(path, static_cast<long long>(at + 8)) + "PNG of " + std::to_string(w) + "x" +
                    std::to_string(h) + " pixels: empty or over the 2^30 pixels a frame may have");
      header = true;
    }
    if (type == "IEND") return;
    at += size_t(len) + 12;
  }
}

}  // namespace

Image ReadImage(const std::string& path) {
  std::error_code ec;
  if (std::filesystem::is_directory(path, ec)) throw Error(path + ": is a folder, not an image");
  if (!std::filesystem::exists(path, ec)) throw Error(path + ": image not found");
  return DecodeImage(ReadFile(path), path);
}

Image DecodeImage(std::string_view bytes, const std::string& path) {
  // Only the decoders of the formats frames come in see the bytes: given anything else,
  // OpenCV would try every decoder it has, and some (DICOM) abort on malformed input.
  const bool png = bytes.size() >= 8 && bytes.compare(0, 8, "\x89PNG\r\n\x1a\n") == 0;
  const bool pnm = bytes.size() >= 3 && bytes[0] == 'P' && bytes[1] >= '1' && bytes[1] <= '6' &&
                   std::isspace(static_cast<unsigned char>(bytes[2]));
  const bool jpeg = bytes.size() >= 3 && static_cast<unsigned char>(bytes[0]) == 0xff &&
                    static_cast<unsigned char>(bytes[1]) == 0xd8 && static_cast<unsigned char>(bytes[2]) == 0xff;
  if (!png && !pnm && !jpeg) throw Error(path + ": not a PNG, PGM or JPEG file");
  if (png) CheckPng(bytes, path);
  cv::Mat m;
  try {
    if (bytes.size() > size_t(1) << 31) throw Error(path + ": image file over 2 GB");
    const cv::Mat raw(1, int(bytes.size()), CV_8UC1, const_cast<char*>(bytes.data()));
    if (!bytes.empty()) m = cv::imdecode(raw, cv::IMREAD_UNCHANGED);
  } catch (const cv::Exception& e) {
    throw Error(path + ": cannot decode image: " + e.err);  // the message without OpenCV's source place
  }
  if (m.empty()) throw Error(path + ": cannot read image (not a PNG, PGM or JPEG file, or damaged)");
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
