// Frame distances of motion graphs (Kovar, Gleicher and Pighin, SIGGRAPH 2002): the
// distance between the window of k frames starting at frame a and the one starting at b
// is the mean squared distance between their point clouds (every joint's world position
// in every frame of the window) after the rigid motion of the floor (rotation about Z,
// translation in XY) that best aligns b's cloud onto a's, in closed form.
//
// All pairs at once: with uniform weights the closed form needs, per pair, three
// windowed cross sums (sum x x' + y y', sum y x' - x y', sum z z'). Those are sums along
// the diagonals of per-frame Gram matrices, so a block of pairs costs one matrix product
// (inner dimension 5 x joints, single precision on coordinates centred per tile) plus a
// running sum along each diagonal in double, computed in tiles on all cores, instead
// of k x joints work for every pair.
#pragma once
#include <Eigen/Core>
#include <functional>
#include <vector>

#include "core/skeleton.h"
#include "retarget/edit_blend.h"

namespace mocap::graph {

// Joint positions of every frame of every clip, concatenated.
struct PointClouds {
  int frames = 0;
  int points = 0;                 // joints per frame
  // frames x points, world coordinates (a frame's points contiguous)
  Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> x, y, z;
  std::vector<int> clip_of;       // per frame: its clip
  std::vector<int> clip_start;    // per clip: its first frame in the concatenation
};
PointClouds MakePointClouds(const Skeleton& skel, const std::vector<Motion>& clips);

struct DistanceOptions {
  int window = 40;   // frames per compared window (k)
  int tile = 512;    // pairs per tile side
  int threads = 0;   // worker threads (0: one per core)
  bool IsValid(std::string* error) const;
};

// Whether the window starting at frame f lies inside one clip.
bool WindowValid(const PointClouds& pc, int window, int f);

// One pair by the closed form on the points themselves (the obvious per-pair method):
// mean squared point distance after alignment, and the transform taking b onto a.
double WindowDistanceNaive(const PointClouds& pc, int window, int a, int b,
                           edit::FloorTransform* b_onto_a = nullptr);
// The aligning transform for a pair (same as the naive one, from the window sums).
edit::FloorTransform WindowAlignment(const PointClouds& pc, int window, int a, int b);

// Distances of the pairs rows [r0, r1) x cols [c0, c1) (frame indices of window starts);
// +infinity where a window leaves its clip.
Eigen::MatrixXd DistanceBlock(const PointClouds& pc, int window, int r0, int r1, int c0, int c1);

// Where a tile lies: its own pairs rows [tile_r0, tile_r1) x cols [tile_c0, tile_c1),
// and the block D computed around it (rows from r0, cols from c0, halo included).
struct TileInfo {
  int r0 = 0, c0 = 0;
  int tile_r0 = 0, tile_r1 = 0, tile_c0 = 0, tile_c1 = 0;
};
// Every pair with a <= b, tile by tile on `threads` threads; `visit` is called from the
// worker threads, one tile at a time per thread. `halo` extends every tile's block by
// that many pairs each way (clamped), for neighbourhood tests.
using TileVisitor = std::function<void(const TileInfo& tile, const Eigen::MatrixXd& D)>;
void ForEachDistanceTile(const PointClouds& pc, const DistanceOptions& opt, int halo,
                         const TileVisitor& visit);

// The whole matrix (frames x frames), for small inputs and tests.
Eigen::MatrixXd DistanceMatrix(const PointClouds& pc, const DistanceOptions& opt);

}  // namespace mocap::graph
