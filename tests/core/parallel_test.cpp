// ParallelFor: every item once, on as many threads as asked, and the first error back.
#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <mutex>
#include <set>
#include <stdexcept>
#include <thread>
#include <vector>

#include "core/parallel.h"

namespace mocap {
namespace {

TEST(ParallelFor, EveryItemOnce) {
  for (int threads : {0, 1, 2, 3, 8}) {
    for (int n : {0, 1, 2, 7, 1000}) {
      std::vector<std::atomic<int>> seen(static_cast<size_t>(n));
      ParallelFor(n, threads, [&](int i) { ++seen[static_cast<size_t>(i)]; });
      for (int i = 0; i < n; ++i) EXPECT_EQ(seen[static_cast<size_t>(i)], 1) << "item " << i << ", threads " << threads;
    }
  }
}

TEST(ParallelFor, UsesTheThreadsAskedFor) {
  std::mutex mu;
  std::set<std::thread::id> ids;
  std::atomic<int> waiting{0};
  // Each of the first two items waits for the other: only two threads can finish them.
  ParallelFor(2, 2, [&](int) {
    {
      std::lock_guard<std::mutex> l(mu);
      ids.insert(std::this_thread::get_id());
    }
    ++waiting;
    while (waiting < 2) std::this_thread::yield();
  });
  EXPECT_EQ(ids.size(), 2u);
  ids.clear();
  ParallelFor(5, 1, [&](int) { ids.insert(std::this_thread::get_id()); });
  ASSERT_EQ(ids.size(), 1u);
  EXPECT_EQ(*ids.begin(), std::this_thread::get_id());  // one thread: the caller's
}

TEST(ParallelFor, TheFirstErrorIsRethrownAndStopsTheRest) {
  for (int threads : {1, 2}) {
    std::atomic<int> ran{0};
    try {
      ParallelFor(10000, threads, [&](int i) {
        ++ran;
        if (i == 3) throw std::runtime_error("item 3 failed");
        // The other items take a while, so that the other thread cannot run through all
        // of them in the moment the failing one takes to unwind (on a loaded machine it
        // once did, with trivial items): the rest would need over 2 s.
        std::this_thread::sleep_for(std::chrono::microseconds(200));
      });
      ADD_FAILURE() << "no exception";
    } catch (const std::runtime_error& e) {
      EXPECT_STREQ(e.what(), "item 3 failed");
    }
    EXPECT_LT(ran, 10000) << "threads " << threads;
  }
}

}  // namespace
}  // namespace mocap
