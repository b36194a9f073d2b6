// V4L2: frame conversion of captured buffers in the formats cameras deliver, and a clear
// message when there is no device.
#include "capture/v4l2_source.h"

#include <gtest/gtest.h>
#include <linux/videodev2.h>

#include "capture/source.h"
#include "core/error.h"

namespace mocap::capture {
namespace {

TEST(V4l2Convert, GreyWithRowPadding) {
  const int w = 5, h = 3, bpl = 8;
  std::vector<uint8_t> buf(size_t(bpl) * h, 0xEE);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) buf[size_t(y * bpl + x)] = uint8_t(10 * y + x);
  const Image img = ConvertV4l2Buffer(buf.data(), buf.size(), w, h, V4L2_PIX_FMT_GREY, bpl);
  ASSERT_EQ(img.bits, 8);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) EXPECT_EQ(img.row8(y)[x], 10 * y + x);
}

TEST(V4l2Convert, YuyvAndUyvyKeepTheLuma) {
  // Two pixels per four bytes: Y0 U Y1 V (YUYV) and U Y0 V Y1 (UYVY).
  const int w = 4, h = 2;
  std::vector<uint8_t> yuyv, uyvy;
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; x += 2) {
      const uint8_t y0 = uint8_t(50 + 10 * y + x), y1 = uint8_t(51 + 10 * y + x);
      yuyv.insert(yuyv.end(), {y0, 128, y1, 130});
      uyvy.insert(uyvy.end(), {128, y0, 130, y1});
    }
  const Image a = ConvertV4l2Buffer(yuyv.data(), yuyv.size(), w, h, V4L2_PIX_FMT_YUYV);
  const Image b = ConvertV4l2Buffer(uyvy.data(), uyvy.size(), w, h, V4L2_PIX_FMT_UYVY);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      EXPECT_EQ(a.row8(y)[x], 50 + 10 * y + x);
      EXPECT_EQ(b.row8(y)[x], 50 + 10 * y + x);
    }
}

TEST(V4l2Convert, Y16IsLittleEndianAndStays16Bit) {
  const int w = 3, h = 2;
  std::vector<uint8_t> buf;
  for (int i = 0; i < w * h; ++i) {
    const uint16_t v = uint16_t(1000 * i + 0x0102);
    buf.push_back(uint8_t(v & 0xff));
    buf.push_back(uint8_t(v >> 8));
  }
  const Image img = ConvertV4l2Buffer(buf.data(), buf.size(), w, h, V4L2_PIX_FMT_Y16);
  ASSERT_EQ(img.bits, 16);
  for (int i = 0; i < w * h; ++i) EXPECT_EQ(img.row16(i / w)[i % w], 1000 * i + 0x0102);
}

TEST(V4l2Convert, Nv12AndRgbGiveLuma) {
  const int w = 4, h = 2;
  std::vector<uint8_t> nv12(size_t(w * h * 3 / 2), 77);
  for (int i = 0; i < w * h; ++i) nv12[size_t(i)] = uint8_t(i * 3);
  const Image a = ConvertV4l2Buffer(nv12.data(), nv12.size(), w, h, V4L2_PIX_FMT_NV12);
  for (int i = 0; i < w * h; ++i) EXPECT_EQ(a.row8(i / w)[i % w], i * 3);
  const uint8_t rgb[] = {255, 0, 0, 0, 255, 0, 0, 0, 255, 200, 200, 200};
  const Image b = ConvertV4l2Buffer(rgb, sizeof(rgb), 4, 1, V4L2_PIX_FMT_RGB24);
  EXPECT_EQ(b.row8(0)[0], 77);   // 0.299 * 255 (BT.601 in 8-bit fixed point, rounded)
  EXPECT_EQ(b.row8(0)[1], 149);  // 0.587 * 255
  EXPECT_EQ(b.row8(0)[2], 29);   // 0.114 * 255
  EXPECT_EQ(b.row8(0)[3], 200);
  const uint8_t bgr[] = {0, 0, 255};
  EXPECT_EQ(ConvertV4l2Buffer(bgr, 3, 1, 1, V4L2_PIX_FMT_BGR24).row8(0)[0], 77);
}

TEST(V4l2Convert, ShortBuffersAndUnknownFormatsAreErrors) {
  std::vector<uint8_t> buf(10);
  EXPECT_THROW(ConvertV4l2Buffer(buf.data(), buf.size(), 4, 4, V4L2_PIX_FMT_GREY), Error);
  EXPECT_THROW(ConvertV4l2Buffer(buf.data(), buf.size(), 4, 4, V4L2_PIX_FMT_Y16), Error);
  EXPECT_THROW(ConvertV4l2Buffer(buf.data(), buf.size(), 2, 1, v4l2_fourcc('X', 'Y', 'Z', 'W')),
               Error);
  try {
    ConvertV4l2Buffer(buf.data(), buf.size(), 2, 1, v4l2_fourcc('X', 'Y', 'Z', 'W'));
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("XYZW"), std::string::npos) << e.what();
  }
}

TEST(V4l2Source, NoDeviceGivesAClearMessage) {
  try {
    OpenCamera("v4l2:/dev/video-mocap-none");
    FAIL() << "opened a device that is not there";
  } catch (const Error& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("/dev/video-mocap-none"), std::string::npos) << m;
    EXPECT_NE(m.find("no such V4L2 device"), std::string::npos) << m;
  }
  // Listing with no devices is an empty list, not a failure.
  std::vector<std::string> notes;
  EXPECT_NO_THROW(ListV4l2Cameras(&notes));
}

}  // namespace
}  // namespace mocap::capture
