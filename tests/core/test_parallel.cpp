// Tests of the parallel loop shared by the fitting and store layers: every index runs once on
// any number of threads, and a body's exception reaches the caller after the threads finish.
#include "gonio/core/parallel.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <atomic>
#include <stdexcept>
#include <thread>
#include <vector>

namespace gonio {
namespace {

TEST(ParallelFor, RunsEveryIndexExactlyOnce) {
  for (const int threads : {1, 2, 3, 8})
    for (const std::size_t count :
         {std::size_t{0}, std::size_t{1}, std::size_t{7}, std::size_t{1000}}) {
      std::vector<std::atomic<int>> runs(count);
      std::atomic<int> total{0};
      parallel_for(count, threads, [&](std::size_t i) {
        runs[i]++;
        total++;
      });
      EXPECT_EQ(total.load(), static_cast<int>(count)) << threads << " threads";
      for (std::size_t i = 0; i < count; ++i) ASSERT_EQ(runs[i].load(), 1) << i;
    }
}

TEST(ParallelFor, UsesSeveralThreadsWhenAsked) {
  // Two bodies that each wait for the other to start can only finish on two threads.
  std::atomic<int> started{0};
  parallel_for(2, 2, [&](std::size_t) {
    started++;
    while (started.load() < 2) std::this_thread::yield();
  });
  EXPECT_EQ(started.load(), 2);
}

TEST(ParallelFor, RethrowsTheBodysExceptionAfterAllThreadsFinish) {
  for (const int threads : {1, 4}) {
    std::atomic<int> running{0}, finished{0};
    try {
      parallel_for(100, threads, [&](std::size_t i) {
        running++;
        if (i == 10) {
          running--;
          throw std::runtime_error("cell 10 failed");
        }
        running--;
        finished++;
      });
      ADD_FAILURE() << "no exception with " << threads << " threads";
    } catch (const std::runtime_error& e) {
      EXPECT_STREQ(e.what(), "cell 10 failed");
    }
    EXPECT_EQ(running.load(), 0) << "a body still ran after the call returned";
    // On one thread the loop stops at the failure.
    if (threads == 1) {
      EXPECT_EQ(finished.load(), 10);
    }
  }
}

TEST(ParallelFor, ZeroThreadsMeansEveryCore) {
  EXPECT_GE(resolve_threads(0), 1);
  EXPECT_EQ(resolve_threads(3), 3);
  EXPECT_EQ(resolve_threads(0), std::max(1, static_cast<int>(std::thread::hardware_concurrency())));
}

}  // namespace
}  // namespace gonio
