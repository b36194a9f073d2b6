// Tests of the viewer's data side (JSON conversions, reprojection residuals, opening
// files), its HTTP server on 127.0.0.1, and the HTML reports.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <thread>

#include "apps/pipeline/html_report.h"
#include "apps/pipeline/viewer_server.h"
#include "capture/frame_store.h"
#include "core/error.h"
#include "core/fileio.h"
#include "data-synth/session_synth.h"
#include "formats/asf_amc.h"
#include "formats/image_io.h"
#include "formats/session.h"
#include "formats/trc.h"
#include "test_util.h"

// After Eigen: a system header httplib pulls in defines names Eigen uses.
#include <httplib.h>

namespace mocap {
namespace {

namespace fs = std::filesystem;

fs::path TempDir(const std::string& name) {
  const fs::path d = fs::temp_directory_path() / ("mocap_viewer_test_" + name + "_" + std::to_string(::getpid()));
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

MarkerTrajectories TwoMarkers() {
  MarkerTrajectories m;
  m.fps = 100;
  m.Resize(3, {"LFHD", "RFHD"});
  for (int f = 0; f < 3; ++f) {
    m.at(f, 0) = Eigen::Vector3d(0.1 * f, 0, 1.5);
    m.at(f, 1) = Eigen::Vector3d(0.1 * f, 0.2, 1.5);
    m.residual[m.index(f, 0)] = m.residual[m.index(f, 1)] = 0.0f;
  }
  m.at(1, 1) = MissingPoint();
  m.residual[m.index(1, 1)] = -1;
  return m;
}

TEST(ViewerJson, MarkersKeepGapsAndSayWhenResidualsAreUnknown) {
  MarkerTrajectories m = TwoMarkers();
  nlohmann::json j = MarkersToViewerJson(m, "mm");
  ASSERT_EQ(j["points"].size(), 3u * 2 * 3);
  EXPECT_TRUE(j["points"][(1 * 2 + 1) * 3].is_null());  // frame 1, marker 1
  EXPECT_DOUBLE_EQ(j["points"][(2 * 2 + 0) * 3].get<double>(), 0.2);
  EXPECT_TRUE(j["residual"].is_null());  // all zero: a file without residuals
  m.residual[m.index(0, 0)] = 0.7f;
  j = MarkersToViewerJson(m, "mm");
  ASSERT_TRUE(j["residual"].is_array());
  EXPECT_DOUBLE_EQ(j["residual"][0].get<double>(), 0.7);
  EXPECT_DOUBLE_EQ(j["residual"][1 * 2 + 1].get<double>(), -1.0);
  EXPECT_DOUBLE_EQ(j["residual"][1].get<double>(), 0.0);  // filled stays 0
  EXPECT_EQ(j["residual_unit"], "mm");
}

TEST(ViewerJson, MotionIsForwardKinematicsOfEveryFrame) {
  Skeleton s;
  Joint root;
  root.name = "root";
  root.channels = {Channel::kXpos, Channel::kYpos, Channel::kZpos, Channel::kZrot};
  s.Add(root);
  Joint child;
  child.name = "tip";
  child.parent = 0;
  child.offset = Eigen::Vector3d(1, 0, 0);
  child.end_site = true;
  s.Add(child);
  s.Finalize();
  Motion mo;
  mo.frame_time = 0.01;
  mo.Resize(2, s.num_channels());
  mo.frame(1)[0] = 1, mo.frame(1)[1] = 2, mo.frame(1)[2] = 3, mo.frame(1)[3] = M_PI / 2;
  const nlohmann::json j = MotionToViewerJson(s, mo);
  EXPECT_DOUBLE_EQ(j["fps"].get<double>(), 100.0);
  ASSERT_EQ(j["positions"].size(), 2u * 2 * 3);
  // Frame 1: root at (1,2,3) turned 90 degrees about Z, so the tip is at (1,3,3).
  EXPECT_NEAR(j["positions"][6 + 3].get<double>(), 1.0, 1e-4);
  EXPECT_NEAR(j["positions"][6 + 4].get<double>(), 3.0, 1e-4);
  EXPECT_NEAR(j["positions"][6 + 5].get<double>(), 3.0, 1e-4);
  EXPECT_TRUE(j["joints"][1]["end_site"].get<bool>());
}

Rig TwoCameras() {
  Rig rig;
  for (int c = 0; c < 2; ++c) {
    Camera cam;
    cam.name = "cam" + std::to_string(c);
    cam.intrinsics.width = 1280, cam.intrinsics.height = 1024;
    cam.intrinsics.fx = cam.intrinsics.fy = 1000, cam.intrinsics.cx = 639.5, cam.intrinsics.cy = 511.5;
    cam.pose.tvec = Eigen::Vector3d(0.5 * c, 0, 5);  // both look along +Z at the origin
    rig.cameras.push_back(cam);
  }
  return rig;
}

TEST(ViewerResiduals, DistanceToTheNearestDetection) {
  const Rig rig = TwoCameras();
  MarkerTrajectories m;
  m.fps = 100;
  m.Resize(1, {"A"});
  m.at(0, 0) = Eigen::Vector3d::Zero();
  Detections det;
  det.Resize(1, 2);
  Eigen::Vector2d p0, p1;
  ASSERT_TRUE(rig.cameras[0].Project(m.at(0, 0), &p0));
  ASSERT_TRUE(rig.cameras[1].Project(m.at(0, 0), &p1));
  det.frames[0][0] = {{p0.x() + 0.3, p0.y() + 0.4}, {p0.x() + 50, p0.y()}};
  det.frames[0][1] = {{p1.x(), p1.y()}};
  std::vector<float> r;
  std::vector<uint8_t> n;
  ReprojectionResiduals(rig, det, 100, m, 3.0, &r, &n);
  EXPECT_NEAR(r[0], std::sqrt(0.25 / 2), 1e-5);
  EXPECT_EQ(n[0], 2);
  det.frames[0][0].clear();
  det.frames[0][1].clear();
  ReprojectionResiduals(rig, det, 100, m, 3.0, &r, &n);
  EXPECT_EQ(r[0], -1.0f);  // no detection near: not seen
}

TEST(ViewerScene, OpensByKindAndNamesBadFiles) {
  const fs::path d = TempDir("scene");
  WriteTrc((d / "take.trc").string(), TwoMarkers());
  WriteFileAtomic((d / "notes.txt").string(), "hello");
  ViewerScene s;
  s.Open({(d / "take.trc").string()});
  ASSERT_EQ(s.items().size(), 1u);
  EXPECT_EQ(s.items()[0].kind, "markers");
  EXPECT_EQ(s.SceneJson()["num_frames"], 3);
  ViewerScene bad;
  EXPECT_THROW(bad.Open({(d / "notes.txt").string()}), UsageError);
  try {
    bad.Open({(d / "missing.bvh").string()});
    FAIL() << "no error for a missing file";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("missing.bvh"), std::string::npos);
  }
  fs::remove_all(d);
}

TEST(ViewerServer, ServesThePageAndTheJsonOnLoopbackOnly) {
  const fs::path d = TempDir("server");
  WriteTrc((d / "take.trc").string(), TwoMarkers());
  fs::create_directories(d / "page");
  WriteFileAtomic((d / "page" / "index.html").string(), "<html>viewer page</html>");
  ViewerScene scene;
  scene.Open({(d / "take.trc").string()});
  ViewerOptions o;
  o.port = 0;
  o.page_dir = (d / "page").string();
  ViewerServer server(scene, o);
  const int port = server.Bind();
  ASSERT_GT(port, 0);
  std::thread t([&] { server.Serve(); });
  httplib::Client cli("127.0.0.1", port);
  auto r = cli.Get("/api/scene");
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 200);
  const auto scene_json = nlohmann::json::parse(r->body);
  EXPECT_EQ(scene_json["items"][0]["kind"], "markers");
  r = cli.Get("/api/item/0");
  ASSERT_TRUE(r);
  EXPECT_EQ(nlohmann::json::parse(r->body)["labels"][1], "RFHD");
  r = cli.Get("/api/item/7");
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 404);
  // A malformed or missing parameter is a bad request; a well-formed one naming nothing
  // (item 0 is no session) is not found.
  for (const char* q : {"/api/session/0/view?camera=x&frame=0", "/api/session/0/view?frame=0",
                        "/api/session/0/image?camera=0&frame=-1", "/api/session/0/image?camera=0&frame=99999999999"}) {
    r = cli.Get(q);
    ASSERT_TRUE(r) << q;
    EXPECT_EQ(r->status, 400) << q << " " << r->body;
  }
  r = cli.Get("/api/session/0/view?camera=0&frame=0");
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 404) << r->body;
  r = cli.Get("/");
  ASSERT_TRUE(r);
  EXPECT_NE(r->body.find("viewer page"), std::string::npos);
  // A page from another origin (DNS rebinding) is refused.
  r = cli.Get("/api/scene", httplib::Headers{{"Host", "example.com:" + std::to_string(port)}});
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 403);
  server.Stop();
  t.join();
  fs::remove_all(d);
}

// A walk of rigid pairs: markers 0-1 and 2-3 keep their distances, except that labels 1
// and 3 swap over frames 40..49.
MarkerTrajectories RigidPairsWithSwap() {
  MarkerTrajectories m;
  m.fps = 100;
  m.Resize(100, {"LFHD", "LBHD", "RFHD", "RBHD", "*0"});
  for (int f = 0; f < 100; ++f) {
    const Eigen::Vector3d base(0.01 * f, 0, 1.6);
    m.at(f, 0) = base;
    m.at(f, 1) = base + Eigen::Vector3d(0, 0.12, 0);
    m.at(f, 2) = base + Eigen::Vector3d(0.3, 0, 0);
    m.at(f, 3) = base + Eigen::Vector3d(0.3, 0.12, 0.05);
    m.at(f, 4) = base + Eigen::Vector3d(0, 0, 0.5);
    for (int k = 0; k < 5; ++k) m.residual[m.index(f, k)] = 0.3f;
    if (f >= 40 && f < 50) std::swap(m.at(f, 1), m.at(f, 3));
  }
  for (int f = 70; f < 80; ++f) m.at(f, 2) = MissingPoint(), m.residual[m.index(f, 2)] = -1;
  m.residual[m.index(80, 2)] = 0;  // one gap-filled sample
  return m;
}

TEST(ViewerServer, ASecondViewerCannotTakeTheSamePort) {
  const fs::path d = TempDir("port");
  WriteTrc((d / "take.trc").string(), TwoMarkers());
  fs::create_directories(d / "page");
  WriteFileAtomic((d / "page" / "index.html").string(), "<html></html>");
  ViewerScene scene;
  scene.Open({(d / "take.trc").string()});
  ViewerOptions o;
  o.port = 0;
  o.page_dir = (d / "page").string();
  ViewerServer first(scene, o);
  o.port = first.Bind();
  ASSERT_GT(o.port, 0);
  ViewerServer second(scene, o);
  EXPECT_THROW(second.Bind(), Error);
  fs::remove_all(d);
}

TEST(HtmlReport, LabelConfidenceFindsASwap) {
  std::vector<int> first;
  const auto c = LabelConfidence(RigidPairsWithSwap(), {}, &first);
  ASSERT_EQ(c.size(), 5u);
  EXPECT_LT(c[1], 0.95);
  EXPECT_LT(c[3], 0.95);
  EXPECT_EQ(first[1], 40);
  EXPECT_TRUE(std::isnan(c[4]));  // unlabelled
}

TEST(HtmlReport, ReconstructionReportIsOneSelfContainedFile) {
  const fs::path d = TempDir("report");
  const std::string p = (d / "recon.html").string();
  Report fig;
  fig.Add("reconstruct", "3D points", 500, "count");
  WriteReconstructionReportHtml(p, RigidPairsWithSwap(), &fig, "take.trc");
  const std::string html = ReadFile(p);
  EXPECT_NE(html.find("<svg"), std::string::npos);
  EXPECT_NE(html.find("RBHD"), std::string::npos);
  EXPECT_NE(html.find("3D points"), std::string::npos);
  EXPECT_EQ(html.find("src="), std::string::npos);  // nothing loaded from elsewhere
  EXPECT_EQ(html.find("<script"), std::string::npos);
  fs::remove_all(d);
}

TEST(HtmlReport, CalibrationReportHasAMapPerCamera) {
  CalibrationReportData data;
  data.rig = TwoCameras();
  for (int i = 0; i < 200; ++i) {
    calib::Residual r;
    r.camera = i % 2;
    r.px = Eigen::Vector2d(6.0 * i, 5.0 * i);
    r.error = Eigen::Vector2d(0.1, -0.05 * (i % 3));
    data.residuals.push_back(r);
    data.points_in_world.push_back(Eigen::Vector3d(0.01 * i, 0, 1));
    data.points_cameras.push_back(2);
    data.wand_lengths_mm.push_back(500 + 0.01 * (i % 7));
  }
  data.wand_length_nominal_mm = 500;
  const fs::path d = TempDir("calib");
  const std::string p = (d / "calib.html").string();
  WriteCalibrationReportHtml(p, data);
  const std::string html = ReadFile(p);
  size_t n = 0;
  for (size_t k = html.find("<svg"); k != std::string::npos; k = html.find("<svg", k + 1)) ++n;
  EXPECT_EQ(n, 2u + 1 + 2);  // two residual maps, the wand histogram, two volume views
  EXPECT_NE(html.find("cam1: 100 points"), std::string::npos);
  fs::remove_all(d);
}

}  // namespace
}  // namespace mocap

// The reports on real pipeline output. With MOCAP_REPORT_DIR set they are also written
// there (how docs/images' report pictures are made).
#include "apps/pipeline/demo.h"
#include "data-synth/rig.h"
#include "data-synth/wand.h"

namespace mocap {
namespace {

std::string ReportPath(const std::string& name) {
  if (const char* d = std::getenv("MOCAP_REPORT_DIR")) return (fs::path(d) / name).string();
  return (TempDir("pipeline_report") / name).string();
}
// Removes the report's temporary folder at the end of a test (kept in MOCAP_REPORT_DIR).
struct RemoveReportDir {
  std::string path;
  ~RemoveReportDir() {
    if (!std::getenv("MOCAP_REPORT_DIR")) fs::remove_all(fs::path(path).parent_path());
  }
};

TEST(HtmlReport, ReconstructionOfASyntheticTakeIsCleanAndConfident) {
  synth::SynthSessionOptions so;
  so.performance.seconds = 2.0;
  so.threads = 2;
  const synth::SynthTruth truth = synth::MakeSynthTruth(so);
  const Detections det = DetectSynthetic(truth, so.render, DetectOptions{}, 2, nullptr, nullptr);
  ReconstructOptions ro;
  ro.threads = 2;
  ReconstructSummary rs;
  const MarkerTrajectories m = Reconstruct(truth.rig, det, truth.fps(), truth.markerset, truth.skeleton, ro, &rs);
  // A clean take: no labelled marker is flagged (the metric raises no false alarm).
  const auto conf = LabelConfidence(m);
  int flagged = 0, rated = 0;
  for (double c : conf)
    if (std::isfinite(c)) ++rated, flagged += c < 0.95;
  EXPECT_GT(rated, 30);
  EXPECT_EQ(flagged, 0);
  Report fig;
  fig.Add("reconstruct", "reprojection residual RMS", rs.rms_residual_px, "px");
  const std::string p = ReportPath("reconstruction-report.html");
  const RemoveReportDir cleanup{p};
  WriteReconstructionReportHtml(p, m, &fig, "synthetic walk, studio-8, 2 s");
  EXPECT_NE(ReadFile(p).find("LFHD"), std::string::npos);
}

TEST(HtmlReport, CalibrationReportFromAWandCalibration) {
  const Rig truth = synth::MakeStudioRig();
  synth::WandWaveOptions wo;
  wo.frames = 600;
  wo.spacings = {0.2, 0.3};
  wo.noise_px = 0.1;
  wo.outlier_fraction = 0.002;
  const synth::WandWave wave = synth::SynthesizeWandWave(truth, wo);
  Rig rig = truth;
  for (Camera& c : rig.cameras) c.has_pose = false, c.pose = CameraPose();
  calib::WandOptions o;
  o.wand = calib::WandSpec::Parse("0.2,0.3");
  o.threads = 2;
  const calib::WandSummary s = calib::CalibrateRigFromWand(wave.detections, o, &rig);
  const CalibrationReportData d = MakeCalibrationReportData(rig, wave.detections, s, o.wand, 2);
  ASSERT_GT(d.wand_lengths_mm.size(), 100u);
  double mean = 0;
  for (double l : d.wand_lengths_mm) mean += l;
  mean /= d.wand_lengths_mm.size();
  EXPECT_NEAR(mean, 500.0, 1.0);  // the triangulated wand is as long as the real one
  EXPECT_GT(d.points_in_world.size(), 3 * d.wand_lengths_mm.size() - 1);
  const std::string p = ReportPath("calibration-report.html");
  const RemoveReportDir cleanup{p};
  WriteCalibrationReportHtml(p, d);
  EXPECT_NE(ReadFile(p).find("cam7"), std::string::npos);
}

}  // namespace
}  // namespace mocap

namespace mocap {
namespace {

constexpr double kViewerPositionTolM = 2e-4;  // the page's JSON rounds positions

// The viewer shows an ASF+AMC take where the Acclaim forward kinematics puts it.
TEST(ViewerScene, OpensAsfAmcAtTheAcclaimPositions) {
  MOCAP_REQUIRE_SHARED_DATA(data);
  const std::string asf_path = data + "/cmu/01.asf", amc_path = data + "/cmu/01_01.amc";
  ViewerScene s;
  s.Open({asf_path, amc_path});
  const ViewerItem* motion = nullptr;
  for (const ViewerItem& it : s.items())
    if (it.kind == "motion") motion = &it;
  ASSERT_NE(motion, nullptr);
  const AsfSkeleton asf = ReadAsf(asf_path);
  const AmcMotion amc = ReadAmc(amc_path, asf);
  const nlohmann::json& j = motion->json;
  ASSERT_EQ(j["num_frames"].get<int>(), amc.num_frames);
  const size_t nj = j["joints"].size();
  const double m_per_unit = 0.0254 / asf.length_unit;
  for (int f = 0; f < amc.num_frames; f += 97) {
    std::vector<Eigen::Matrix3d> R;
    std::vector<Eigen::Vector3d> tip;
    AsfForwardKinematics(asf, amc.frame(f), &R, &tip);
    // File axes are Y up: world (X, Y, Z) = (x, -z, y).
    for (const Eigen::Vector3d& t : tip) {
      const Eigen::Vector3d w(t.x() * m_per_unit, -t.z() * m_per_unit, t.y() * m_per_unit);
      double best = 1e9;
      for (size_t k = 0; k < nj; ++k) {
        const size_t o = (size_t(f) * nj + k) * 3;
        const Eigen::Vector3d p(j["positions"][o].get<double>(), j["positions"][o + 1].get<double>(),
                                j["positions"][o + 2].get<double>());
        best = std::min(best, (p - w).norm());
      }
      EXPECT_LT(best, kViewerPositionTolM) << "frame " << f;
    }
  }
}

// The camera view of a session with stored frames serves the frame's own pixels.
TEST(ViewerScene, CameraViewServesTheStoredFrame) {
  const fs::path d = TempDir("frames");
  synth::SynthSessionOptions o;
  o.performance.seconds = 0.05;
  o.write_frames = true;
  const synth::SynthTruth t = synth::MakeSynthTruth(o);
  synth::WriteSynthSession(d.string(), o, t);
  ViewerScene s;
  s.Open({d.string()});
  int item = -1;
  for (size_t i = 0; i < s.items().size(); ++i)
    if (s.items()[i].kind == "session") item = static_cast<int>(i);
  ASSERT_GE(item, 0);
  for (int cam : {0, 5}) {
    Image img;
    ASSERT_TRUE(s.FrameImage8(item, cam, 3, &img));
    const Image ref = ReadImage(FramePath(d.string(), t.rig.cameras[cam].name, 3));
    EXPECT_EQ(img.width, ref.width);
    EXPECT_EQ(img.height, ref.height);
    EXPECT_EQ(img.data, ref.data);
  }
  Image none;
  EXPECT_FALSE(s.FrameImage8(item, 0, 10000, &none));
  // The same frames in a recorder's frame store, without PNG files: the same images.
  const fs::path st = TempDir("store-frames");
  WriteSessionInfo(st.string(), ReadSessionInfo(d.string()));
  {
    const SessionInfo info = ReadSessionInfo(d.string());
    capture::FrameStoreWriter w(st.string(), info.cameras);
    for (int f = 0; f < info.frame_count; ++f)
      for (int c = 0; c < int(info.cameras.size()); ++c) {
        capture::FrameMeta m;
        m.camera = c;
        m.frame = f;
        w.Append(m, ReadImage(FramePath(d.string(), info.cameras[size_t(c)], f)));
      }
  }
  ViewerScene v;
  v.Open({st.string()});
  ASSERT_EQ(v.items().size(), 1u);
  EXPECT_TRUE(v.items()[0].json["has_frames"].get<bool>());
  Image a, b;
  ASSERT_TRUE(v.FrameImage8(0, 5, 3, &a));
  ASSERT_TRUE(s.FrameImage8(item, 5, 3, &b));
  EXPECT_EQ(a.data, b.data);
  fs::remove_all(st);
  fs::remove_all(d);
}

}  // namespace
}  // namespace mocap
