// Residual plots with OpenCV's drawing functions.
#include "calibrate/quality.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "core/error.h"
#include "core/fileio.h"

namespace mocap::calib {

void WriteResidualPlot(const std::string& path, const Camera& cam, int camera,
                       const std::vector<Residual>& residuals) {
  const int W = cam.intrinsics.width, H = cam.intrinsics.height;
  const double scale = std::min(1.0, 1024.0 / std::max(W, H));
  cv::Mat img(static_cast<int>(H * scale) + 40, static_cast<int>(W * scale), CV_8UC3, cv::Scalar(24, 24, 24));
  constexpr int kGrid = 16;
  std::vector<Eigen::Vector2d> sum(kGrid * kGrid, Eigen::Vector2d::Zero());
  std::vector<int> count(kGrid * kGrid, 0);
  double sq = 0;
  int n = 0;
  for (const Residual& r : residuals) {
    if (r.camera != camera) continue;
    sq += r.error.squaredNorm();
    ++n;
  }
  const double rms = n ? std::sqrt(sq / n) : 0;
  for (const Residual& r : residuals) {
    if (r.camera != camera) continue;
    // Green at zero error through yellow to red at 3 x RMS.
    const double t = std::clamp(rms > 0 ? r.error.norm() / (3 * rms) : 0.0, 0.0, 1.0);
    const cv::Scalar col(0, 255 * (1 - t) + 40 * t, 255 * std::min(1.0, 2 * t));
    cv::circle(img, cv::Point2d(r.px.x() * scale, r.px.y() * scale), 1, col, cv::FILLED);
    const int gx = std::clamp(static_cast<int>(r.px.x() / W * kGrid), 0, kGrid - 1);
    const int gy = std::clamp(static_cast<int>(r.px.y() / H * kGrid), 0, kGrid - 1);
    sum[gy * kGrid + gx] += r.error;
    ++count[gy * kGrid + gx];
  }
  // Mean error per cell, magnified so that the RMS draws as a third of a cell.
  const double cell = W * scale / kGrid;
  const double mag = rms > 0 ? cell / 3 / rms : 1;
  for (int gy = 0; gy < kGrid; ++gy)
    for (int gx = 0; gx < kGrid; ++gx) {
      const int k = gy * kGrid + gx;
      if (count[k] < 3) continue;
      const Eigen::Vector2d m = sum[k] / count[k];
      const cv::Point2d c((gx + 0.5) * W * scale / kGrid, (gy + 0.5) * H * scale / kGrid);
      cv::arrowedLine(img, c, c + cv::Point2d(m.x() * mag, m.y() * mag), cv::Scalar(255, 200, 80), 1,
                      cv::LINE_AA, 0, 0.3);
    }
  char buf[256];
  std::snprintf(buf, sizeof(buf), "%s  %d points  RMS %.3f px  arrows: cell mean x%.0f", cam.name.c_str(), n, rms, mag);
  cv::putText(img, buf, cv::Point(8, img.rows - 14), cv::FONT_HERSHEY_SIMPLEX, 0.5, cv::Scalar(230, 230, 230), 1,
              cv::LINE_AA);
  std::vector<uchar> png;
  if (!cv::imencode(".png", img, png)) throw Error(path + ": cannot encode the plot");
  WriteFileAtomic(path, std::string_view(reinterpret_cast<const char*>(png.data()), png.size()));
}

double IntrinsicsShiftPx(const Intrinsics& given, const Intrinsics& refined) {
  double worst = 0;
  for (int i = 0; i <= 8; ++i)
    for (int j = 0; j <= 8; ++j) {
      const Eigen::Vector2d px(given.width * i / 8.0, given.height * j / 8.0);
      const Eigen::Vector2d xn = given.Undistort(px);
      double xd = 0, yd = 0;
      refined.Distort(xn.x(), xn.y(), &xd, &yd);
      const Eigen::Vector2d moved(refined.fx * xd + refined.cx, refined.fy * yd + refined.cy);
      const double d = (moved - px).norm();
      worst = std::isfinite(d) ? std::max(worst, d) : std::numeric_limits<double>::infinity();
    }
  return worst;
}

std::vector<std::string> IntrinsicsShiftWarnings(const Rig& given, const Rig& refined,
                                                 const std::vector<double>& rms_px) {
  std::vector<std::string> out;
  for (int c = 0; c < refined.size() && c < given.size(); ++c) {
    const Intrinsics &a = given.cameras[size_t(c)].intrinsics, &b = refined.cameras[size_t(c)].intrinsics;
    const double shift = IntrinsicsShiftPx(a, b);
    const double rms = size_t(c) < rms_px.size() ? rms_px[size_t(c)] : 0;
    if (shift <= std::max(2.0, 10 * rms)) continue;
    char m[400];
    std::snprintf(m, sizeof(m),
                  "camera '%s': refining its intrinsics moved its projection by up to %.1f px (fx %.1f -> %.1f, "
                  "cx %.1f -> %.1f, cy %.1f -> %.1f): views that do not fill the image and the depth do not "
                  "determine the intrinsics; compare with `mocap calibrate intrinsics`, or calibrate without "
                  "--refine-intrinsics",
                  refined.cameras[size_t(c)].name.c_str(), shift, a.fx, b.fx, a.cx, b.cx, a.cy, b.cy);
    out.push_back(m);
  }
  return out;
}

}  // namespace mocap::calib
