// A real recording: strawlab/MultiCamSelfCal's 4-camera rig and one LED waved through
// it, calibrated with the cameras' given intrinsics, compared after a similarity
// alignment with the camera centres the data set ships (original_cam_centers.dat).
#include <gtest/gtest.h>

#include <fstream>
#include <sstream>

#include "calibrate/geometry.h"
#include "calibrate/wand.h"
#include "core/rotation.h"
#include "test_util.h"

namespace mocap::calib {
namespace {

// Agreement with the shipped centres, as a fraction of the rig's size (the LED gives no
// scale: the comparison is up to a similarity). The shipped centres are themselves
// another tool's estimate with no stated accuracy; we measure 3.8% (31 mm of 808 mm),
// stable under changes of the distortion model, while a mirrored or mis-chained rig is
// off by tens of percent. The residual bound is what real centroids of a 659 x 494
// camera give.
constexpr double kCentreAgreementFraction = 0.05;
constexpr double kRmsTolPx = 1.0;

std::vector<std::vector<double>> ReadMatrix(const std::string& path) {
  std::ifstream in(path);
  EXPECT_TRUE(in.good()) << path;
  std::vector<std::vector<double>> m;
  std::string line;
  while (std::getline(in, line)) {
    std::stringstream ss(line);
    std::vector<double> row;
    std::string tok;
    while (ss >> tok) row.push_back(tok == "NaN" || tok == "nan" ? std::nan("") : std::stod(tok));
    if (!row.empty()) m.push_back(row);
  }
  return m;
}

Intrinsics ReadRad(const std::string& path) {
  std::ifstream in(path);
  std::map<std::string, double> v;
  std::string key, eq;
  double val;
  while (in >> key >> eq >> val) v[key] = val;
  Intrinsics K;
  K.width = 659;
  K.height = 494;
  K.fx = v["K11"];
  K.fy = v["K22"];
  K.cx = v["K13"];
  K.cy = v["K23"];
  // Caltech toolbox order: kc1 kc2 radial, kc3 kc4 tangential.
  K.dist = {v["kc1"], v["kc2"], v["kc3"], v["kc4"], 0};
  return K;
}

TEST(MultiCamSelfCal, FourCameraLed) {
  MOCAP_REQUIRE_SHARED_DATA(data);
  const std::string dir = data + "/calib/multicamselfcal-4cam/";
  const auto pts = ReadMatrix(dir + "points.dat");
  const auto vis = ReadMatrix(dir + "IdMat.dat");
  const auto centres = ReadMatrix(dir + "original_cam_centers.dat");
  ASSERT_EQ(pts.size(), 12u);
  ASSERT_EQ(vis.size(), 4u);
  ASSERT_EQ(centres.size(), 4u);
  const int frames = static_cast<int>(vis[0].size());
  Rig rig;
  for (int c = 0; c < 4; ++c) {
    Camera cam;
    cam.name = "cam" + std::to_string(c + 1);
    cam.intrinsics = ReadRad(dir + "basename" + std::to_string(c + 1) + ".rad");
    cam.has_pose = false;
    rig.cameras.push_back(cam);
  }
  Detections det;
  det.Resize(frames, 4);
  for (int f = 0; f < frames; ++f)
    for (int c = 0; c < 4; ++c)
      if (vis[c][f] > 0.5 && std::isfinite(pts[3 * c][f])) det.frames[f][c].push_back({pts[3 * c][f], pts[3 * c + 1][f], 1, 1});
  WandOptions opt;
  opt.wand.spacings = {0};
  opt.upright = false;
  const WandSummary s = CalibrateRigFromWand(det, opt, &rig);
  Rig ref = rig;
  for (int c = 0; c < 4; ++c)
    ref.cameras[c].pose.tvec = -(ref.cameras[c].pose.R() * Eigen::Vector3d(centres[c][0], centres[c][1], centres[c][2]));
  // Orientations are not shipped: compare centres only.
  std::vector<Eigen::Vector3d> a, b;
  for (int c = 0; c < 4; ++c) {
    a.push_back(rig.cameras[c].pose.CentreInWorld());
    b.push_back(Eigen::Vector3d(centres[c][0], centres[c][1], centres[c][2]));
  }
  const Similarity sim = AlignPoints(a, b, true);
  double size = 0, worst = 0;
  for (int c = 0; c < 4; ++c) {
    size = std::max(size, (b[c] - b[(c + 1) % 4]).norm());
    worst = std::max(worst, (sim(a[c]) - b[c]).norm());
  }
  std::printf("4-camera LED: %d frames used, RMS %.3f px (initial %.3f); centres agree within %.2f mm "
              "of a %.0f mm rig (%.2f%%)\n",
              s.frames_used, s.rms_px, s.initial_rms_px, 1000 * worst, 1000 * size, 100 * worst / size);
  for (const auto& q : s.cameras) std::printf("  %s: %d points, RMS %.3f px\n", q.name.c_str(), q.points, q.rms_px);
  EXPECT_LT(s.rms_px, kRmsTolPx);
  EXPECT_LT(worst, kCentreAgreementFraction * size);
}

}  // namespace
}  // namespace mocap::calib
