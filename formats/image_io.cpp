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

constexpr uint64_t kMaxPixels = uint64_t(1) << 28;  // 268 megapixels

void CheckPixels(uint64_t w, uint64_t h, const std::string& kind, const std::string& path, size_t at) {
  if (w == 0 || h == 0 || w * h > kMaxPixels)
    throw Error(AtByte(path, static_cast<long long>(at)) + kind + " of " + std::to_string(w) + "x" +
                std::to_string(h) + " pixels: empty or over the 2^28 pixels an image may have");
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
      CheckPixels(BigEndian32(p + 8), BigEndian32(p + 12), "PNG", path, at + 8);
      header = true;
    }
    if (type == "IEND") return;
    at += size_t(len) + 12;
  }
}

// A PNM header (P1..P6: magic, width, height, maxval but for bitmaps, comments) and
// whether the file can hold the pixels it announces: the decoder would allocate them
// first (a 20-byte file announcing a gigapixel).
void CheckPnm(std::string_view b, const std::string& path) {
  const int kind = b[1] - '0';
  size_t at = 2;
  const auto number = [&](const char* what) {
    while (at < b.size()) {
      if (b[at] == '#') {
        while (at < b.size() && b[at] != '\n') ++at;
      } else if (std::isspace(static_cast<unsigned char>(b[at]))) {
        ++at;
      } else {
        break;
      }
    }
    const size_t start = at;
    uint64_t v = 0;
    while (at < b.size() && std::isdigit(static_cast<unsigned char>(b[at])) && v < (uint64_t(1) << 40))
      v = v * 10 + uint64_t(b[at++] - '0');
    if (at == start) throw Error(AtByte(path, static_cast<long long>(start)) + "PNM header: expected the " + what);
    return v;
  };
  const uint64_t w = number("width"), h = number("height");
  CheckPixels(w, h, "PNM", path, 3);
  const uint64_t maxval = (kind == 1 || kind == 4) ? 1 : number("maximum value");
  if (maxval == 0 || maxval > 65535) throw Error(AtByte(path, static_cast<long long>(at)) + "PNM maximum value out of range");
  const uint64_t channels = (kind == 3 || kind == 6) ? 3 : 1, bytes = maxval > 255 ? 2 : 1;
  uint64_t need = 0;
  if (kind == 4) need = (w + 7) / 8 * h;
  else if (kind >= 5) need = w * h * channels * bytes;
  else need = w * h * channels;  // text: at least a digit per sample
  if (b.size() - std::min(b.size(), at + 1) < need)
    throw Error(AtByte(path, static_cast<long long>(b.size())) + "PNM cut short: " + std::to_string(w) + "x" +
                std::to_string(h) + " pixels need " + std::to_string(need) + " bytes of data");
}

// A JPEG's frame size, from its start-of-frame marker, and an end-of-image marker after
// its first scan.
void CheckJpegSize(std::string_view b, const std::string& path) {
  size_t at = 2;
  while (at + 4 <= b.size()) {
    if (static_cast<unsigned char>(b[at]) != 0xff) return;  // the decoder will say what is wrong
    const unsigned m = static_cast<unsigned char>(b[at + 1]);
    if (m == 0xd8 || m == 0x01 || (m >= 0xd0 && m <= 0xd7)) {
      at += 2;
      continue;
    }
    const size_t len = size_t(static_cast<unsigned char>(b[at + 2])) << 8 | static_cast<unsigned char>(b[at + 3]);
    const bool sof = m >= 0xc0 && m <= 0xcf && m != 0xc4 && m != 0xc8 && m != 0xcc;
    if (sof && at + 9 <= b.size()) {
      const auto u = [&](size_t i) { return uint64_t(static_cast<unsigned char>(b[i])); };
      CheckPixels(u(at + 7) << 8 | u(at + 8), u(at + 5) << 8 | u(at + 6), "JPEG", path, at);
    }
    if (m == 0xda) {
      // The scan's entropy-coded data never holds 0xFF 0xD9 (a data 0xFF is followed by
      // 0x00, restart markers are 0xD0-0xD7): without an end-of-image marker after the
      // first scan the file was cut short, and the decoder would fill the rest grey.
      if (b.find("\xff\xd9", at + 2) == std::string_view::npos)
        throw Error(AtByte(path, static_cast<long long>(b.size())) +
                    "JPEG cut short: no end-of-image marker after the image data");
      return;
    }
    if (len < 2) return;
    at += 2 + len;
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
  if (pnm) CheckPnm(bytes, path);
  if (jpeg) CheckJpegSize(bytes, path);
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
