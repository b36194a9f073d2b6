// Work spread over threads: the one pool the libraries share.
#pragma once
#include <functional>

namespace mocap {

// Runs `fn(i)` for every i in [0, n), on `threads` threads (0: one per core; never more
// threads than items, and on the calling thread alone when that is one). Items are
// handed out in increasing order as threads come free, so `fn` must not depend on the
// order they finish in. The first exception `fn` throws stops the handing out and is
// rethrown here once every thread has finished its current item.
void ParallelFor(int n, int threads, const std::function<void(int)>& fn);

}  // namespace mocap
