// Residual plots with OpenCV's drawing functions.
#include "calibrate/quality.h"

#include <algorithm>
#include <cmath>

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

}  // namespace mocap::calib
