// Labelling without a T-pose: the built-in performer in arbitrary, moving poses, its
// markers handed to LabelTracks as shuffled, unlabelled tracks (whole, or broken by
// occlusions), with and without markers the set does not know.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <random>

#include "core/body_model.h"
#include "core/rotation.h"
#include "data-synth/performer.h"
#include "reconstruct/label.h"
#include "reconstruct/label_test_util.h"

namespace mocap {
namespace {

constexpr double kFps = 120.0;

// A motion of the built-in skeleton in no particular pose: every rotation channel
// swings about a random angle (up to 0.9 rad; the arms lowered or raised by up to
// 1.4 rad on top) with a random amplitude and frequency; the body turns slowly.
Motion ArbitraryMotion(const Skeleton& skel, double seconds, uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(-1, 1), pos(0, 1);
  Motion m;
  m.frame_time = 1 / kFps;
  m.num_frames = static_cast<int>(seconds * kFps);
  m.num_channels = skel.num_channels();
  m.values.assign(size_t(m.num_frames) * m.num_channels, 0.0);
  struct Swing {
    double base, amp, hz, phase;
  };
  std::vector<Swing> sw(m.num_channels);
  for (const Joint& j : skel.joints)
    for (size_t c = 0; c < j.channels.size(); ++c) {
      Swing& s = sw[j.first_channel + c];
      const bool arm = j.name == "LeftArm" || j.name == "RightArm";
      s.base = 0.9 * u(rng) + (arm && c == 0 ? 1.4 * u(rng) : 0.0);
      s.amp = 0.15 + 0.45 * pos(rng);
      s.hz = 0.3 + 0.9 * pos(rng);
      s.phase = kPi * u(rng);
    }
  const double heading = kPi * u(rng);
  for (int f = 0; f < m.num_frames; ++f) {
    const double t = f / kFps;
    double* v = &m.values[size_t(f) * m.num_channels];
    for (int c = 6; c < m.num_channels; ++c) v[c] = sw[c].base + sw[c].amp * std::sin(2 * kPi * sw[c].hz * t + sw[c].phase);
    v[0] = 0.3 * std::sin(0.5 * t);
    v[1] = 0.2 * t;
    v[2] = 1.0;
    v[3] = heading + 0.4 * t;           // Zrot: turning
    v[4] = 0.3 * std::sin(0.7 * t);     // Yrot: leaning
    v[5] = 0.2 * std::sin(0.9 * t + 1); // Xrot
  }
  return m;
}

// One track per run of samples of each marker, shuffled by `seed`; `truth[i]` is the
// marker track i follows.
std::vector<Track> TracksOf(const MarkerTrajectories& mt, uint32_t seed, std::vector<int>* truth) {
  std::mt19937 rng(seed);
  return testing::TracksOf(mt, &rng, truth);
}

struct LabelCount {
  int correct = 0, wrong = 0, unlabelled = 0;  // tracks
  long correct_samples = 0, samples = 0;       // samples of known markers' tracks
};

// `truth[i]` is the marker-set index track i follows, or -1 for a marker the set lacks.
LabelCount Count(const std::vector<Track>& tracks, const std::vector<int>& truth) {
  LabelCount c;
  for (size_t i = 0; i < tracks.size(); ++i) {
    const int l = tracks[i].label;
    if (truth[i] >= 0) c.samples += tracks[i].samples();
    if (l < 0) {
      ++c.unlabelled;
    } else if (l == truth[i]) {
      ++c.correct;
      c.correct_samples += tracks[i].samples();
    } else {
      ++c.wrong;
    }
  }
  return c;
}

constexpr double kSeconds = 3.0;
constexpr int kSeeds = 4;

TEST(LabelFromStructure, ArbitraryPosesAreLabelledWithoutATPose) {
  const Skeleton skel = BuiltinSkeleton();
  const MarkerSet ms = BuiltinMarkerSet();
  for (uint32_t seed = 1; seed <= kSeeds; ++seed) {
    SCOPED_TRACE(seed);
    const MarkerTrajectories mt = synth::MarkerTrajectoriesOf(skel, ms, ArbitraryMotion(skel, kSeconds, seed));
    std::vector<int> truth;
    std::vector<Track> tracks = TracksOf(mt, seed, &truth);
    LabelSummary s;
    LabelTracks(&tracks, mt.num_frames, kFps, ms, skel, LabelOptions{}, &s);
    EXPECT_FALSE(s.fit_accepted);  // not a pose the rest template fits
    EXPECT_TRUE(s.structure);
    const LabelCount c = Count(tracks, truth);
    EXPECT_EQ(c.wrong, 0);
    EXPECT_EQ(c.correct, 41);
    // The template is the subject: its size is found to 2 %.
    EXPECT_NEAR(s.structure_scale, 1.0, 0.02);
  }
}

TEST(LabelFromStructure, SubjectOfAnotherSize) {
  // The same marker set on a performer 10 % larger: distances scale.
  const Skeleton skel = BuiltinSkeleton();
  const MarkerSet ms = BuiltinMarkerSet();
  constexpr double kSize = 1.1;
  Skeleton big = skel;
  for (Joint& j : big.joints) j.offset *= kSize;
  MarkerSet big_ms = ms;
  for (MarkerDef& d : big_ms.markers) d.offset_in_segment *= kSize;
  const MarkerTrajectories mt = synth::MarkerTrajectoriesOf(big, big_ms, ArbitraryMotion(big, kSeconds, 7));
  std::vector<int> truth;
  std::vector<Track> tracks = TracksOf(mt, 7, &truth);
  LabelSummary s;
  LabelTracks(&tracks, mt.num_frames, kFps, ms, skel, LabelOptions{}, &s);
  const LabelCount c = Count(tracks, truth);
  EXPECT_EQ(c.wrong, 0);
  EXPECT_EQ(c.correct, 41);
  EXPECT_NEAR(s.structure_scale, kSize, 0.02);
}

// Share of the samples that must carry their (correct) label. Measured: 0.89-0.93 over
// these three takes (0.88-1.00 over seeds 1-12, none wrong; 0.60-0.67 before resumed
// trajectories were labelled at their first point from the segment posed there). The
// goal is all of them; missed: a trajectory resuming while the rest of its segment and
// its neighbours are hidden too, or after its segment turned far, stays unlabelled.
constexpr double kMinLabelledShareAfterOcclusions = 0.85;

TEST(LabelFromStructure, LabelsReturnAfterOcclusions) {
  // Every marker hidden for 10 to 40 frames at a random time after the first second,
  // some twice: the trajectories that resume are new tracks and must take their label
  // back.
  const Skeleton skel = BuiltinSkeleton();
  const MarkerSet ms = BuiltinMarkerSet();
  for (uint32_t seed = 1; seed <= 3; ++seed) {
    SCOPED_TRACE(seed);
    MarkerTrajectories mt = synth::MarkerTrajectoriesOf(skel, ms, ArbitraryMotion(skel, kSeconds, 10 + seed));
    std::mt19937 rng(seed);
    testing::HideMarkers(&mt, static_cast<int>(kFps), &rng);
    std::vector<int> truth;
    std::vector<Track> tracks = TracksOf(mt, seed, &truth);
    LabelSummary s;
    const MarkerTrajectories out = LabelTracks(&tracks, mt.num_frames, kFps, ms, skel, LabelOptions{}, &s);
    const LabelCount c = Count(tracks, truth);
    std::printf("seed %u: %d tracks labelled correctly, %d wrongly, %d unlabelled; %.1f %% of the samples labelled\n",
                seed, c.correct, c.wrong, c.unlabelled, 100.0 * c.correct_samples / std::max<long>(1, c.samples));
    EXPECT_EQ(c.wrong, 0);
    EXPECT_GT(s.relabelled_tracks, 0);
    EXPECT_GE(c.correct_samples, kMinLabelledShareAfterOcclusions * c.samples);
    EXPECT_GE(out.num_markers(), 41);
  }
}

TEST(LabelFromStructure, UnknownMarkersStayUnlabelled) {
  // Two markers the set does not have: one on the left thigh (rigid with LTHI and
  // LKNE, at neither's place), one drifting about the body. Neither takes a label.
  const Skeleton skel = BuiltinSkeleton();
  const MarkerSet ms = BuiltinMarkerSet();
  MarkerSet worn = ms;
  worn.markers.push_back({"XTHI", "LeftUpLeg", Eigen::Vector3d(0.07, 0.03, -0.30)});
  const Motion motion = ArbitraryMotion(skel, kSeconds, 21);
  const MarkerTrajectories worn_mt = synth::MarkerTrajectoriesOf(skel, worn, motion);
  MarkerTrajectories mt;
  std::vector<std::string> names = worn.Labels();
  names.push_back("XDRIFT");
  mt.fps = kFps;
  mt.Resize(worn_mt.num_frames, names);
  for (int f = 0; f < mt.num_frames; ++f) {
    for (int k = 0; k < worn_mt.num_markers(); ++k) mt.at(f, k) = worn_mt.at(f, k);
    const double t = f / kFps;
    mt.at(f, worn_mt.num_markers()) = worn_mt.at(f, 0) + Eigen::Vector3d(0.3 * std::sin(t), 0.3 * std::cos(1.3 * t), 0.2);
  }
  std::vector<int> truth;
  std::vector<Track> tracks = TracksOf(mt, 21, &truth);
  for (int& k : truth)
    if (k >= static_cast<int>(ms.markers.size())) k = -1;  // not in the set
  LabelSummary s;
  LabelTracks(&tracks, mt.num_frames, kFps, ms, skel, LabelOptions{}, &s);
  const LabelCount c = Count(tracks, truth);
  EXPECT_EQ(c.wrong, 0);
  EXPECT_EQ(c.unlabelled, 2);
  EXPECT_EQ(c.correct, 41);
}

TEST(LabelFromStructure, NoTemplateNoLabels) {
  // A marker set without segments (bare labels) has no structure to match: nothing is
  // labelled, everything is kept as unlabelled trajectories.
  const Skeleton skel = BuiltinSkeleton();
  const MarkerSet ms = BuiltinMarkerSet();
  MarkerSet bare;
  for (const MarkerDef& d : ms.markers) bare.markers.push_back({d.name, "", Eigen::Vector3d::Zero()});
  const MarkerTrajectories mt = synth::MarkerTrajectoriesOf(skel, ms, ArbitraryMotion(skel, kSeconds, 3));
  std::vector<int> truth;
  std::vector<Track> tracks = TracksOf(mt, 3, &truth);
  LabelSummary s;
  LabelTracks(&tracks, mt.num_frames, kFps, bare, skel, LabelOptions{}, &s);
  EXPECT_EQ(s.labelled_tracks, 0);
  EXPECT_EQ(s.unlabelled_tracks, 41);
}

TEST(LabelFromStructure, OffKeepsTheRejectedFitUnlabelled) {
  const Skeleton skel = BuiltinSkeleton();
  const MarkerSet ms = BuiltinMarkerSet();
  const MarkerTrajectories mt = synth::MarkerTrajectoriesOf(skel, ms, ArbitraryMotion(skel, kSeconds, 4));
  std::vector<int> truth;
  std::vector<Track> tracks = TracksOf(mt, 4, &truth);
  LabelOptions o;
  o.structure = false;
  LabelSummary s;
  LabelTracks(&tracks, mt.num_frames, kFps, ms, skel, o, &s);
  EXPECT_FALSE(s.fit_accepted);
  EXPECT_EQ(s.labelled_tracks, 0);
}

TEST(LabelFromStructure, TPoseTakesStillUseTheTemplateFit) {
  // The synthetic walk starts in a T-pose: the rest template fits and labels it.
  const Skeleton skel = BuiltinSkeleton();
  const MarkerSet ms = BuiltinMarkerSet();
  synth::PerformanceOptions po;
  po.seconds = 2.0;
  const MarkerTrajectories mt = synth::MarkerTrajectoriesOf(skel, ms, synth::MakePerformance(skel, po));
  std::vector<int> truth;
  std::vector<Track> tracks = TracksOf(mt, 5, &truth);
  LabelSummary s;
  LabelTracks(&tracks, mt.num_frames, kFps, ms, skel, LabelOptions{}, &s);
  EXPECT_TRUE(s.fit_accepted);
  EXPECT_FALSE(s.structure);
  const LabelCount c = Count(tracks, truth);
  EXPECT_EQ(c.correct, 41);
}

// The same after an accepted start-up fit: the synthetic walk from its T-pose, every
// marker hidden once or twice for 10 to 40 frames after the first second. Measured:
// 96.3-97.3 % of the samples labelled over seeds 1-3, none wrong (94.1-100 % over seeds
// 1-12, one track wrong in seeds 8 and 11; 77.0-81.5 % over seeds 1-3 when only the rigid
// prediction and the nearest neighbour carried an accepted fit's labels).
constexpr double kMinLabelledShareAfterOcclusionsFromTheFit = 0.9;

TEST(LabelFromStructure, LabelsReturnAfterOcclusionsFromTheTemplateFit) {
  const Skeleton skel = BuiltinSkeleton();
  const MarkerSet ms = BuiltinMarkerSet();
  synth::PerformanceOptions po;
  po.seconds = 5.0;
  const MarkerTrajectories walk = synth::MarkerTrajectoriesOf(skel, ms, synth::MakePerformance(skel, po));
  for (uint32_t seed = 1; seed <= 3; ++seed) {
    SCOPED_TRACE(seed);
    MarkerTrajectories mt = walk;
    std::mt19937 rng(seed);
    testing::HideMarkers(&mt, static_cast<int>(kFps), &rng);
    std::vector<int> truth;
    std::vector<Track> tracks = TracksOf(mt, seed, &truth);
    LabelSummary s;
    LabelTracks(&tracks, mt.num_frames, kFps, ms, skel, LabelOptions{}, &s);
    EXPECT_TRUE(s.fit_accepted);
    const LabelCount c = Count(tracks, truth);
    std::printf("from the fit, seed %u: %d tracks labelled correctly, %d wrongly, %d unlabelled; %.1f %% of the "
                "samples labelled\n", seed, c.correct, c.wrong, c.unlabelled,
                100.0 * c.correct_samples / std::max<long>(1, c.samples));
    EXPECT_EQ(c.wrong, 0);
    EXPECT_GE(c.correct_samples, kMinLabelledShareAfterOcclusionsFromTheFit * c.samples);
  }
}

TEST(LabelFromStructure, AMarkerSetOfPartOfTheMarkersWornLabelsThoseMarkers) {
  // A full suit worn, a set of its first 20 markers (pelvis, legs, CLAV, STRN) given:
  // its centroid is far below the suit's, yet its T-pose fit is found and its markers
  // labelled; the other 21 stay unlabelled.
  const Skeleton skel = BuiltinSkeleton();
  const MarkerSet full = BuiltinMarkerSet();
  MarkerSet part = full;
  part.markers.resize(20);
  synth::PerformanceOptions po;
  po.seconds = 2.0;
  const MarkerTrajectories mt = synth::MarkerTrajectoriesOf(skel, full, synth::MakePerformance(skel, po));
  std::vector<int> truth;
  std::vector<Track> tracks = TracksOf(mt, 6, &truth);
  for (int& t : truth)
    if (t >= 20) t = -1;  // markers the set lacks
  LabelSummary s;
  LabelTracks(&tracks, mt.num_frames, kFps, part, skel, LabelOptions{}, &s);
  EXPECT_TRUE(s.fit_accepted);
  const LabelCount c = Count(tracks, truth);
  EXPECT_EQ(c.wrong, 0);
  EXPECT_EQ(c.correct, 20);
}

}  // namespace
}  // namespace mocap
