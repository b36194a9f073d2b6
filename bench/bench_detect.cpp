// Marker detection on a 1280x1024 IR frame with 50 markers, side by side with OpenCV's
// threshold + connectedComponentsWithStats, OpenCV's SimpleBlobDetector (bright blobs),
// and a plain streaming read of the same bytes (the memory-bandwidth floor).
//   ./build/bench/bench_detect
#include <benchmark/benchmark.h>

#include <cmath>
#include <cstring>
#include <numeric>
#include <opencv2/features2d.hpp>
#include <opencv2/imgproc.hpp>

#include "data-synth/render.h"
#include "data-synth/rig.h"
#include "reconstruct/detect.h"

namespace {

using namespace mocap;

const Image& Frame() {
  static const Image img = [] {
    const Camera cam = synth::MakeStudioRig().cameras[0];
    std::vector<Eigen::Vector3d> pts;
    for (int i = 0; i < 50; ++i) {
      const double a = i * 2.399963, r = 0.05 + 0.9 * std::sqrt((i + 0.5) / 50);
      pts.emplace_back(r * std::cos(a), r * std::sin(a), 0.3 + 1.4 * ((i * 37) % 50) / 50.0);
    }
    synth::RenderOptions o;
    const auto v = synth::ViewMarkers(cam, pts, {}, o);
    return synth::RenderFrame(cam, pts, v, o, 0, 0);
  }();
  return img;
}

cv::Mat AsMat(const Image& img) {
  return cv::Mat(img.height, img.width, CV_8UC1, const_cast<uint8_t*>(img.data.data()));
}

void BM_Detect(benchmark::State& st) {
  const Image& img = Frame();
  const DetectOptions o;
  size_t n = 0;
  for (auto _ : st) {
    auto c = DetectMarkers(img, o);
    n = c.size();
    benchmark::DoNotOptimize(c.data());
  }
  st.counters["blobs"] = static_cast<double>(n);
  st.SetBytesProcessed(st.iterations() * static_cast<int64_t>(img.data.size()));
}
BENCHMARK(BM_Detect)->Unit(benchmark::kMicrosecond);

void BM_OpenCvThresholdComponents(benchmark::State& st) {
  const cv::Mat m = AsMat(Frame());
  cv::Mat bin, labels, stats, centroids;
  int n = 0;
  for (auto _ : st) {
    cv::threshold(m, bin, 39, 255, cv::THRESH_BINARY);
    n = cv::connectedComponentsWithStats(bin, labels, stats, centroids, 8, CV_32S);
    benchmark::DoNotOptimize(centroids.data);
  }
  st.counters["blobs"] = n - 1;
  st.SetBytesProcessed(st.iterations() * static_cast<int64_t>(m.total()));
}
BENCHMARK(BM_OpenCvThresholdComponents)->Unit(benchmark::kMicrosecond);

void BM_OpenCvSimpleBlobDetector(benchmark::State& st) {
  const cv::Mat m = AsMat(Frame());
  cv::SimpleBlobDetector::Params p;
  p.filterByColor = true;
  p.blobColor = 255;  // markers are bright
  p.minThreshold = 30;
  p.maxThreshold = 200;
  p.minArea = 2;
  p.filterByCircularity = false;
  p.filterByConvexity = false;
  p.filterByInertia = false;
  auto det = cv::SimpleBlobDetector::create(p);
  std::vector<cv::KeyPoint> kp;
  for (auto _ : st) {
    det->detect(m, kp);
    benchmark::DoNotOptimize(kp.data());
  }
  st.counters["blobs"] = static_cast<double>(kp.size());
  st.SetBytesProcessed(st.iterations() * static_cast<int64_t>(m.total()));
}
BENCHMARK(BM_OpenCvSimpleBlobDetector)->Unit(benchmark::kMicrosecond);

void BM_StreamingRead(benchmark::State& st) {
  const Image& img = Frame();
  const size_t n = img.data.size() / 8;
  for (auto _ : st) {
    uint64_t acc = 0;
    const uint8_t* p = img.data.data();
    for (size_t i = 0; i < n; ++i) {
      uint64_t v;
      std::memcpy(&v, p + 8 * i, 8);
      acc |= v;
    }
    benchmark::DoNotOptimize(acc);
  }
  st.SetBytesProcessed(st.iterations() * static_cast<int64_t>(img.data.size()));
}
BENCHMARK(BM_StreamingRead)->Unit(benchmark::kMicrosecond);

}  // namespace

BENCHMARK_MAIN();
