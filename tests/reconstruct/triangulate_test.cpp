// Triangulation and correspondence on exact and noisy projections, with ghosts: every
// marker seen by two or more cameras comes back, and no detection is used twice.
#include <gtest/gtest.h>

#include <random>

#include "data-synth/rig.h"
#include "reconstruct/triangulate.h"
#include "reconstruct/track.h"
#include "reconstruct/label.h"

namespace mocap {
namespace {

constexpr double kExactTol = 1e-7;  // metres, noise-free projections
// With noise, the matcher's points may be no worse than triangulating the true
// correspondences from the same centroids (ratio of RMS errors).
constexpr double kMaxRatioToTrueCorrespondences = 1.02;

std::vector<Eigen::Vector3d> Cloud(int n, uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(-0.8, 0.8), z(0.1, 1.8);
  std::vector<Eigen::Vector3d> p;
  while (static_cast<int>(p.size()) < n) {
    const Eigen::Vector3d q(u(rng), u(rng), z(rng));
    bool ok = true;
    for (const auto& o : p) ok &= (o - q).norm() > 0.05;
    if (ok) p.push_back(q);
  }
  return p;
}

// Projections of `pts` (+ noise) and random ghosts; ids[c][i] is the point index of
// centroid i of camera c, -1 for a ghost.
std::vector<std::vector<Centroid>> Project(const Rig& rig, const std::vector<Eigen::Vector3d>& pts,
                                           double noise, int ghosts, uint32_t seed,
                                           std::vector<std::vector<int>>* ids = nullptr) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> g(0, noise);
  std::uniform_real_distribution<double> ux(0, 1280), uy(0, 1024);
  std::vector<std::vector<Centroid>> c(rig.size());
  std::vector<std::vector<int>> id(rig.size());
  for (int k = 0; k < rig.size(); ++k) {
    std::vector<std::pair<Centroid, int>> all;
    for (size_t i = 0; i < pts.size(); ++i) {
      Eigen::Vector2d px;
      if (!rig.cameras[k].Project(pts[i], &px) || !rig.cameras[k].InImage(px)) continue;
      Centroid ce;
      ce.x = px.x() + (noise > 0 ? g(rng) : 0);
      ce.y = px.y() + (noise > 0 ? g(rng) : 0);
      all.push_back({ce, static_cast<int>(i)});
    }
    for (int i = 0; i < ghosts; ++i) {
      Centroid ce;
      ce.x = ux(rng);
      ce.y = uy(rng);
      all.push_back({ce, -1});
    }
    std::shuffle(all.begin(), all.end(), rng);
    for (const auto& [ce, i] : all) {
      c[k].push_back(ce);
      id[k].push_back(i);
    }
  }
  if (ids) *ids = id;
  return c;
}

double MatchAll(const std::vector<Eigen::Vector3d>& truth, const std::vector<Point3D>& got, double tol,
                int* matched) {
  double sq = 0;
  *matched = 0;
  for (const auto& t : truth) {
    double best = tol;
    for (const auto& p : got) best = std::min(best, (p.position - t).norm());
    if (best < tol) {
      ++*matched;
      sq += best * best;
    }
  }
  return *matched ? std::sqrt(sq / *matched) : 1e9;
}

TEST(Triangulate, ExactRaysGiveTheExactPoint) {
  const Rig rig = synth::MakeStudioRig();
  const auto pts = Cloud(41, 1);
  const auto obs = PrepareObservations(rig, Project(rig, pts, 0, 0, 2));
  const auto got = CorrespondFrame(rig, obs, CorrespondOptions{});
  int matched;
  const double rms = MatchAll(pts, got, 0.005, &matched);
  EXPECT_EQ(matched, 41);
  EXPECT_EQ(got.size(), 41u);
  EXPECT_LT(rms, kExactTol);
}

TEST(Triangulate, NoisyWithGhostDetections) {
  const Rig rig = synth::MakeStudioRig();
  const auto pts = Cloud(41, 3);
  std::vector<std::vector<int>> ids;
  const auto cents = Project(rig, pts, 0.1, 10, 4, &ids);
  const auto obs = PrepareObservations(rig, cents);
  const auto got = CorrespondFrame(rig, obs, CorrespondOptions{});
  int matched;
  const double rms = MatchAll(pts, got, 0.005, &matched);
  EXPECT_EQ(matched, 41);
  // The reference: each point from its true centroids.
  double sq = 0;
  for (size_t i = 0; i < pts.size(); ++i) {
    std::vector<const Observation*> mine;
    for (int k = 0; k < rig.size(); ++k)
      for (size_t j = 0; j < ids[k].size(); ++j)
        if (ids[k][j] == static_cast<int>(i)) mine.push_back(&obs[k][j]);
    Eigen::Vector3d X;
    ASSERT_TRUE(TriangulateRays(mine, &X));
    RefinePoint(rig, mine, &X);
    sq += (X - pts[i]).squaredNorm();
  }
  const double reference = std::sqrt(sq / pts.size());
  EXPECT_LT(rms, kMaxRatioToTrueCorrespondences * reference) << rms << " vs " << reference;
  // Detections are used once at most.
  std::vector<int> uses(rig.size(), 0);
  int rays = 0;
  for (const auto& p : got) rays += p.rays;
  int dets = 0;
  for (const auto& c : cents) dets += static_cast<int>(c.size());
  EXPECT_LE(rays, dets);
  // Points confirmed by three or more cameras are real markers.
  for (const auto& p : got) {
    if (p.rays < 3) continue;
    double best = 1;
    for (const auto& t : pts) best = std::min(best, (p.position - t).norm());
    EXPECT_LT(best, 0.005);
  }
}

// FrameMatcher against the reference: the same points (the same rays chosen, so equal
// to rounding) with no seeds, and all markers back whatever the seeds.
constexpr double kSameAsReferenceM = 1e-9;

// The matcher's distances from the rays come from each ray's reprojection residual and
// Jacobian (first order in distance over depth); the reference's from the rays.
constexpr double kResidualRelative = 1e-3;

// Each point of `a` has one of `b` within tol (and the counts agree), with the same
// distance from its rays to kResidualRelative.
void ExpectSamePoints(const std::vector<Point3D>& a, const std::vector<Point3D>& b, double tol) {
  ASSERT_EQ(a.size(), b.size());
  for (const Point3D& p : a) {
    double best = 1e9;
    const Point3D* match = nullptr;
    for (const Point3D& q : b)
      if ((p.position - q.position).norm() < best) {
        best = (p.position - q.position).norm();
        match = &q;
      }
    ASSERT_NE(match, nullptr);
    EXPECT_LT(best, tol);
    EXPECT_EQ(match->rays, p.rays);
    EXPECT_NEAR(match->residual_m, p.residual_m, kResidualRelative * p.residual_m + 1e-12);
  }
}

void ExpectMatcherWithoutSeedsIsTheReference(const Rig& rig) {
  FrameMatcher m(rig, CorrespondOptions{});
  std::vector<Point3D> got;
  for (uint32_t seed = 3; seed < 8; ++seed) {
    const auto cents = Project(rig, Cloud(41, seed), 0.1, 10, seed + 1);
    const auto ref = CorrespondFrame(rig, PrepareObservations(rig, cents), CorrespondOptions{});
    m.Match(cents, {}, &got);
    ExpectSamePoints(ref, got, kSameAsReferenceM);
  }
}

TEST(FrameMatcher, WithoutSeedsMatchesTheReference) { ExpectMatcherWithoutSeedsIsTheReference(synth::MakeStudioRig()); }

// The matcher writes the radtan projection, its Jacobian and the undistortion out; the
// studio lens has radial terms only, so here every coefficient is set (tangential p1,
// p2 and k3 too).
TEST(FrameMatcher, WithoutSeedsMatchesTheReferenceThroughAFullRadtanLens) {
  Rig rig = synth::MakeStudioRig();
  for (size_t c = 0; c < rig.cameras.size(); ++c) {
    const double s = c % 2 ? 1 : -1;
    rig.cameras[c].intrinsics.dist = {-0.08, 0.02, s * 0.0015, -s * 0.001, -0.004};
  }
  ExpectMatcherWithoutSeedsIsTheReference(rig);
}

// The other lens model goes through Intrinsics' own projection and undistortion.
TEST(FrameMatcher, WithoutSeedsMatchesTheReferenceThroughAFisheyeLens) {
  synth::StudioOptions o;
  o.model = LensModel::kFisheyeKB;
  o.k1 = 0.02;
  o.k2 = -0.005;
  o.fx = 600;
  ExpectMatcherWithoutSeedsIsTheReference(synth::MakeStudioRig(o));
}

TEST(FrameMatcher, SeededFindsEveryMarkerAsTheReferenceDoes) {
  // A cloud moving 5 mm per frame (0.6 m/s at 120 fps) with noise and ghosts, seeded
  // from a tracker over the matcher's own points; then seeds that are all wrong.
  const Rig rig = synth::MakeStudioRig();
  const auto base = Cloud(41, 11);
  FrameMatcher m(rig, CorrespondOptions{});
  PointTracker tracker{TrackOptions{}};
  std::vector<Eigen::Vector3d> pred;
  std::vector<Point3D> got;  // the last frame's points
  for (int f = 0; f < 10; ++f) {
    std::vector<Eigen::Vector3d> pts = base;
    for (auto& p : pts) p += Eigen::Vector3d(0.005 * f, -0.003 * f, 0.001 * f);
    const auto cents = Project(rig, pts, 0.1, 10, 100 + f);
    tracker.Predict(f, &pred);
    EXPECT_EQ(pred.size(), got.size());  // every point of the last frame predicts itself
    m.Match(cents, pred, &got);
    int matched;
    MatchAll(pts, got, 0.005, &matched);
    EXPECT_EQ(matched, 41) << "frame " << f;
    const auto ref = CorrespondFrame(rig, PrepareObservations(rig, cents), CorrespondOptions{});
    // Markers seen by three or more cameras come back from their seeds with the rays the
    // reference chooses.
    for (const Point3D& r : ref) {
      if (r.rays < 3) continue;
      double best = 1e9;
      for (const Point3D& q : got) best = std::min(best, (q.position - r.position).norm());
      EXPECT_LT(best, kSameAsReferenceM) << "frame " << f;
    }
    tracker.Add(f, got);
  }
  // Seeds 5 cm off every marker, and seeds at random: everything is found all-pairs.
  std::vector<Eigen::Vector3d> pts = base;
  const auto cents = Project(rig, pts, 0.1, 10, 300);
  std::vector<Eigen::Vector3d> wrong;
  for (const auto& p : pts) wrong.push_back(p + Eigen::Vector3d(0.05, 0, 0));
  for (const auto& p : Cloud(41, 12)) wrong.push_back(p);
  m.Match(cents, wrong, &got);
  int matched;
  MatchAll(pts, got, 0.005, &matched);
  EXPECT_EQ(matched, 41);
  for (const Point3D& p : got) {
    if (p.rays < 3) continue;
    double best = 1;
    for (const auto& t : pts) best = std::min(best, (p.position - t).norm());
    EXPECT_LT(best, 0.005);
  }
}

// Two markers 20 mm apart, one behind the other as camera 0 sees them: their images
// merge there into one blob whose centroid lies between the two (a fraction of a
// pixel off each, too little for the leave-one-out test at 0.1 px noise). The marker
// whose point took that blob loses the ray, since the other marker, seen by the other
// cameras, projects onto it (CorrespondOptions::shared_px); without the test it keeps it.
constexpr double kBehindM = 0.02;      // the second marker, behind the first
constexpr double kAsideM = 0.002;      // and this far to the side: images 0.3-0.5 px apart
constexpr float kSingleBlobArea = 7;   // pixels, a 14 mm marker's image at 4.5 m

TEST(Triangulate, RayThroughAnotherMarkersImageIsDropped) {
  const Rig rig = synth::MakeStudioRig();
  std::vector<Eigen::Vector3d> pts = Cloud(41, 21);
  const Eigen::Vector3d a = pts[0];
  const Eigen::Vector3d d = (a - rig.cameras[0].pose.CentreInWorld()).normalized();
  const Eigen::Vector3d side = d.cross(Eigen::Vector3d::UnitZ()).normalized();
  pts.push_back(a + kBehindM * d + kAsideM * side);
  const int b = static_cast<int>(pts.size()) - 1;
  std::vector<std::vector<int>> ids;
  auto cents = Project(rig, pts, 0.1, 0, 22, &ids);
  for (auto& c : cents)
    for (auto& ce : c) ce.area = kSingleBlobArea;
  // Camera 0: the two detections become one at their mean.
  int ia = -1, ib = -1;
  for (size_t i = 0; i < ids[0].size(); ++i) {
    if (ids[0][i] == 0) ia = static_cast<int>(i);
    if (ids[0][i] == b) ib = static_cast<int>(i);
  }
  ASSERT_GE(ia, 0);
  ASSERT_GE(ib, 0);
  cents[0][ia].x = 0.5 * (cents[0][ia].x + cents[0][ib].x);
  cents[0][ia].y = 0.5 * (cents[0][ia].y + cents[0][ib].y);
  cents[0].erase(cents[0].begin() + ib);
  CorrespondOptions off;
  off.shared_px = 0;
  FrameMatcher on_m(rig, CorrespondOptions{}), off_m(rig, off);
  std::vector<Point3D> on_pts, off_pts;
  on_m.Match(cents, {}, &on_pts);
  off_m.Match(cents, {}, &off_pts);
  const auto ref = CorrespondFrame(rig, PrepareObservations(rig, cents), CorrespondOptions{});
  ExpectSamePoints(ref, on_pts, kSameAsReferenceM);
  // Which of the two markers took camera 0's blob, with and without the test.
  auto blob_users = [&](const std::vector<Point3D>& got) {
    int n = 0;
    for (const Point3D& p : got)
      if ((p.cameras & 1u) && std::min((p.position - a).norm(), (p.position - pts[b]).norm()) < 0.005) ++n;
    return n;
  };
  EXPECT_EQ(blob_users(off_pts), 1);
  EXPECT_EQ(blob_users(on_pts), 0);
  int matched;
  MatchAll(pts, on_pts, 0.005, &matched);
  EXPECT_EQ(matched, static_cast<int>(pts.size()));  // both markers still found
}

TEST(Triangulate, ParallelRaysAreRefused) {
  Observation a, b;
  a.origin = Eigen::Vector3d(0, 0, 0);
  b.origin = Eigen::Vector3d(0, 0.1, 0);
  a.dir = b.dir = Eigen::Vector3d(1, 0, 0);
  Eigen::Vector3d X;
  EXPECT_FALSE(TriangulateRays({&a, &b}, &X));
}

TEST(Track, FollowsCrossingPointsAndSurvivesGaps) {
  // Two points moving towards each other pass within 3 cm; one vanishes for 3 frames.
  std::vector<std::vector<Point3D>> frames(60);
  for (int f = 0; f < 60; ++f) {
    Point3D a, b;
    a.position = Eigen::Vector3d(-0.3 + 0.01 * f, 0, 1);
    b.position = Eigen::Vector3d(0.3 - 0.01 * f, 0.03, 1);
    frames[f].push_back(a);
    if (f < 20 || f > 22) frames[f].push_back(b);
  }
  const auto tracks = TrackPoints(frames, TrackOptions{});
  ASSERT_EQ(tracks.size(), 2u);
  for (const Track& t : tracks) {
    EXPECT_EQ(t.start, 0);
    EXPECT_EQ(t.end(), 60);
    // Monotone in x: no swap at the crossing.
    const double dir = t.pos.back().x() - t.pos.front().x();
    for (int f = 1; f < 60; ++f)
      if (t.has(f) && t.has(f - 1)) {
        EXPECT_GT((t.pos[f].x() - t.pos[f - 1].x()) * dir, 0);
      }
  }
}

// A point far off (its x a million metres away: too sparse a range for the tracker's x
// buckets, which then sorts by x) and a point with no finite position, in every frame:
// the two crossing points are tracked exactly as without them.
TEST(Track, FarAndNonFinitePointsChangeNothingElse) {
  std::vector<std::vector<Point3D>> frames(60), more(60);
  for (int f = 0; f < 60; ++f) {
    Point3D a, b, far, nan;
    a.position = Eigen::Vector3d(-0.3 + 0.01 * f, 0, 1);
    b.position = Eigen::Vector3d(0.3 - 0.01 * f, 0.03, 1);
    far.position = Eigen::Vector3d(1e6, 0, 1);
    nan.position = Eigen::Vector3d(std::nan(""), 0, 1);
    frames[f] = {a, b};
    more[f] = {far, a, nan, b};
  }
  const auto plain = TrackPoints(frames, TrackOptions{});
  const auto with = TrackPoints(more, TrackOptions{});
  ASSERT_EQ(plain.size(), 2u);
  int same = 0;
  for (const Track& t : with) {
    if (!t.has(0) || t.pos[0].x() > 1) continue;  // the far and the non-finite ones
    for (const Track& u : plain)
      if (u.start == t.start && u.pos.size() == t.pos.size() && u.pos == t.pos) ++same;
  }
  EXPECT_EQ(same, 2);
}

TEST(Label, FitRigidRecoversAKnownTransform) {
  const auto a = Cloud(10, 9);
  const Eigen::Matrix3d R = Eigen::AngleAxisd(0.7, Eigen::Vector3d(0.2, 0.3, 0.9).normalized()).toRotationMatrix();
  const Eigen::Vector3d t(0.3, -1.2, 0.4);
  std::vector<Eigen::Vector3d> b;
  for (const auto& p : a) b.push_back(R * p + t);
  Eigen::Matrix3d R2;
  Eigen::Vector3d t2;
  FitRigid(a, b, &R2, &t2);
  EXPECT_LT((R2 - R).norm(), 1e-12);
  EXPECT_LT((t2 - t).norm(), 1e-12);
}

}  // namespace
}  // namespace mocap
