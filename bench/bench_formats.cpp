// Reading and writing speed of the BVH and C3D code in MB/s, each beside the obvious
// istream/ostream implementation written here, with the ratio as a counter
// ("x_naive": how many times faster than the naive code on the same bytes).
// Inputs: ../shared/data/cmu/01_01.bvh and c3d/Vicon.c3d (MOCAP_SHARED_DATA overrides),
// plus a synthetic 20000-frame, 41-marker C3D built in memory.
#include <benchmark/benchmark.h>

#include <chrono>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <functional>
#include <sstream>

#include "core/fileio.h"
#include "formats/bvh.h"
#include "formats/c3d.h"

namespace {

using namespace mocap;

std::string DataDir() {
  if (const char* e = std::getenv("MOCAP_SHARED_DATA")) return e;
  return (std::filesystem::path(__FILE__).parent_path().parent_path().parent_path() / "shared" / "data").string();
}
const std::string& BvhText() {
  static const std::string t = [] {
    try {
      return ReadFile(DataDir() + "/cmu/01_01.bvh");
    } catch (...) {
      return std::string();
    }
  }();
  return t;
}
const std::string& ViconBytes() {
  static const std::string t = [] {
    try {
      return ReadFile(DataDir() + "/c3d/Vicon.c3d");
    } catch (...) {
      return std::string();
    }
  }();
  return t;
}
const MarkerTrajectories& LargeMarkers() {
  static const MarkerTrajectories m = [] {
    MarkerTrajectories t;
    t.fps = 120;
    std::vector<std::string> names;
    for (int k = 0; k < 41; ++k) names.push_back("Male:M" + std::to_string(k));
    t.Resize(20000, names);
    for (int f = 0; f < t.num_frames; ++f)
      for (int k = 0; k < 41; ++k) {
        if ((f * 7 + k) % 97 == 0) continue;
        t.at(f, k) = Eigen::Vector3d(std::sin(f * 0.01 + k), std::cos(f * 0.013), 1 + 0.01 * k);
        t.residual[t.index(f, k)] = 0.3f;
      }
    return t;
  }();
  return m;
}
const std::string& LargeC3d() {
  static const std::string b = C3dToBytes(LargeMarkers());
  return b;
}

// ---- the naive implementations ----

// BVH the textbook way: an istringstream, one token at a time.
struct NaiveBvh {
  struct J {
    std::string name;
    int parent;
    double off[3];
    std::vector<std::string> ch;
  };
  std::vector<J> joints;
  int frames = 0;
  double frame_time = 0;
  std::vector<double> values;
};
NaiveBvh NaiveParseBvh(const std::string& text) {
  NaiveBvh b;
  std::istringstream in(text);
  std::string tok;
  std::vector<int> stack;
  int last = -1;
  while (in >> tok) {
    if (tok == "ROOT" || tok == "JOINT") {
      NaiveBvh::J j;
      in >> j.name;
      j.parent = stack.empty() ? -1 : stack.back();
      b.joints.push_back(j);
      last = int(b.joints.size()) - 1;
    } else if (tok == "End") {
      in >> tok;
      NaiveBvh::J j;
      j.name = "End";
      j.parent = stack.back();
      b.joints.push_back(j);
      last = int(b.joints.size()) - 1;
    } else if (tok == "{") {
      stack.push_back(last);
    } else if (tok == "}") {
      stack.pop_back();
    } else if (tok == "OFFSET") {
      for (double& o : b.joints[last].off) in >> o;
    } else if (tok == "CHANNELS") {
      int n;
      in >> n;
      b.joints[last].ch.resize(n);
      for (auto& c : b.joints[last].ch) in >> c;
    } else if (tok == "MOTION") {
      break;
    }
  }
  in >> tok >> b.frames >> tok >> tok >> b.frame_time;
  size_t nch = 0;
  for (auto& j : b.joints) nch += j.ch.size();
  b.values.resize(nch * b.frames);
  for (double& v : b.values) in >> v;
  return b;
}
std::string NaiveWriteBvh(const NaiveBvh& b) {
  std::ostringstream o;
  o.precision(8);
  o << "MOTION\nFrames: " << b.frames << "\nFrame Time: " << b.frame_time << "\n";
  const size_t nch = b.frames ? b.values.size() / b.frames : 0;
  for (int f = 0; f < b.frames; ++f) {
    for (size_t c = 0; c < nch; ++c) o << (c ? " " : "") << b.values[f * nch + c];
    o << "\n";
  }
  return o.str();
}

// C3D the textbook way: an istream and read() per field, Intel float files only.
std::vector<float> NaiveReadC3d(const std::string& bytes) {
  std::istringstream in(bytes);
  uint16_t w[12];
  in.read(reinterpret_cast<char*>(w), sizeof(w));
  const int points = w[1], analog = w[2], first = w[3], last = w[4], start = w[8];
  in.seekg(std::streamoff(start - 1) * 512);
  const size_t n = size_t(last - first + 1) * (size_t(points) * 4 + analog);
  std::vector<float> v(n);
  for (float& x : v) in.read(reinterpret_cast<char*>(&x), 4);
  return v;
}
std::string NaiveWriteC3d(const MarkerTrajectories& m) {
  std::ostringstream o;
  const std::string header(2048, '\0');
  o.write(header.data(), header.size());
  for (int f = 0; f < m.num_frames; ++f)
    for (int k = 0; k < m.num_markers(); ++k) {
      const bool ok = m.valid(f, k);
      const float v[4] = {ok ? float(m.at(f, k).x() * 1000) : 0.0f, ok ? float(m.at(f, k).y() * 1000) : 0.0f,
                          ok ? float(m.at(f, k).z() * 1000) : 0.0f, ok ? 0.0f : -1.0f};
      for (float x : v) o.write(reinterpret_cast<const char*>(&x), 4);
    }
  return o.str();
}

// Seconds per call of `f`, best of a few runs: the naive side of each ratio.
double SecondsPerCall(const std::function<void()>& f) {
  double best = 1e300;
  for (int r = 0; r < 3; ++r) {
    const auto t0 = std::chrono::steady_clock::now();
    f();
    best = std::min(best, std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
  }
  return best;
}
void Ratio(benchmark::State& st, double naive_seconds, double ours_seconds) {
  st.counters["x_naive"] = naive_seconds / ours_seconds;
}
double OursPerIteration(benchmark::State& st, std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count() /
         std::max<double>(1, double(st.iterations()));
}

// ---- benchmarks ----

void BM_ParseBvh(benchmark::State& st) {
  const std::string& t = BvhText();
  if (t.empty()) return st.SkipWithError("01_01.bvh not found (set MOCAP_SHARED_DATA)");
  const double naive = SecondsPerCall([&] { benchmark::DoNotOptimize(NaiveParseBvh(t)); });
  const auto t0 = std::chrono::steady_clock::now();
  for (auto _ : st) benchmark::DoNotOptimize(ParseBvh(t, "01_01.bvh"));
  Ratio(st, naive, OursPerIteration(st, t0));
  st.SetBytesProcessed(int64_t(st.iterations()) * int64_t(t.size()));
}
BENCHMARK(BM_ParseBvh)->Unit(benchmark::kMillisecond)->MinTime(2.0);

void BM_ParseBvhNaiveIstream(benchmark::State& st) {
  const std::string& t = BvhText();
  if (t.empty()) return st.SkipWithError("01_01.bvh not found");
  for (auto _ : st) benchmark::DoNotOptimize(NaiveParseBvh(t));
  st.SetBytesProcessed(int64_t(st.iterations()) * int64_t(t.size()));
}
BENCHMARK(BM_ParseBvhNaiveIstream)->Unit(benchmark::kMillisecond)->MinTime(2.0);

void BM_WriteBvh(benchmark::State& st) {
  const std::string& t = BvhText();
  if (t.empty()) return st.SkipWithError("01_01.bvh not found");
  const BvhFile f = ParseBvh(t, "01_01.bvh");
  const NaiveBvh nb = NaiveParseBvh(t);
  const double naive = SecondsPerCall([&] { benchmark::DoNotOptimize(NaiveWriteBvh(nb)); });
  size_t bytes = 0;
  const auto t0 = std::chrono::steady_clock::now();
  for (auto _ : st) {
    const std::string s = BvhToString(f.skeleton, f.motion);
    bytes = s.size();
    benchmark::DoNotOptimize(s.data());
  }
  Ratio(st, naive, OursPerIteration(st, t0));
  st.SetBytesProcessed(int64_t(st.iterations()) * int64_t(bytes));
}
BENCHMARK(BM_WriteBvh)->Unit(benchmark::kMillisecond)->MinTime(2.0);

void BM_WriteBvhNaiveOstream(benchmark::State& st) {
  const std::string& t = BvhText();
  if (t.empty()) return st.SkipWithError("01_01.bvh not found");
  const NaiveBvh nb = NaiveParseBvh(t);
  size_t bytes = 0;
  for (auto _ : st) {
    const std::string s = NaiveWriteBvh(nb);
    bytes = s.size();
    benchmark::DoNotOptimize(s.data());
  }
  st.SetBytesProcessed(int64_t(st.iterations()) * int64_t(bytes));
}
BENCHMARK(BM_WriteBvhNaiveOstream)->Unit(benchmark::kMillisecond)->MinTime(2.0);

void ReadC3dBench(benchmark::State& st, const std::string& bytes) {
  const double naive = SecondsPerCall([&] { benchmark::DoNotOptimize(NaiveReadC3d(bytes)); });
  const auto t0 = std::chrono::steady_clock::now();
  for (auto _ : st) benchmark::DoNotOptimize(ParseC3d(bytes, "bench.c3d"));
  Ratio(st, naive, OursPerIteration(st, t0));
  st.SetBytesProcessed(int64_t(st.iterations()) * int64_t(bytes.size()));
}
void BM_ReadC3dVicon(benchmark::State& st) {
  if (ViconBytes().empty()) return st.SkipWithError("Vicon.c3d not found");
  ReadC3dBench(st, ViconBytes());
}
BENCHMARK(BM_ReadC3dVicon)->Unit(benchmark::kMillisecond)->MinTime(2.0);
void BM_ReadC3dLarge(benchmark::State& st) { ReadC3dBench(st, LargeC3d()); }
BENCHMARK(BM_ReadC3dLarge)->Unit(benchmark::kMillisecond)->MinTime(2.0);

void BM_ReadC3dLargeNaiveIstream(benchmark::State& st) {
  for (auto _ : st) benchmark::DoNotOptimize(NaiveReadC3d(LargeC3d()));
  st.SetBytesProcessed(int64_t(st.iterations()) * int64_t(LargeC3d().size()));
}
BENCHMARK(BM_ReadC3dLargeNaiveIstream)->Unit(benchmark::kMillisecond)->MinTime(2.0);

void BM_WriteC3dLarge(benchmark::State& st) {
  const MarkerTrajectories& m = LargeMarkers();
  const double naive = SecondsPerCall([&] { benchmark::DoNotOptimize(NaiveWriteC3d(m)); });
  size_t bytes = 0;
  const auto t0 = std::chrono::steady_clock::now();
  for (auto _ : st) {
    const std::string b = C3dToBytes(m);
    bytes = b.size();
    benchmark::DoNotOptimize(b.data());
  }
  Ratio(st, naive, OursPerIteration(st, t0));
  st.SetBytesProcessed(int64_t(st.iterations()) * int64_t(bytes));
}
BENCHMARK(BM_WriteC3dLarge)->Unit(benchmark::kMillisecond)->MinTime(2.0);

void BM_WriteC3dLargeNaiveOstream(benchmark::State& st) {
  size_t bytes = 0;
  for (auto _ : st) {
    const std::string b = NaiveWriteC3d(LargeMarkers());
    bytes = b.size();
    benchmark::DoNotOptimize(b.data());
  }
  st.SetBytesProcessed(int64_t(st.iterations()) * int64_t(bytes));
}
BENCHMARK(BM_WriteC3dLargeNaiveOstream)->Unit(benchmark::kMillisecond)->MinTime(2.0);

}  // namespace

BENCHMARK_MAIN();
