// The parallel loops and the worker team under them (cpp/src/parallel.h, worker_team.cpp):
// every item exactly once, whoever runs it, with jobs back to back, after the workers fell
// asleep, nested, and from two threads at once.
#include <atomic>
#include <chrono>
#include <thread>
#include <vector>

#include "../../cpp/src/parallel.h"
#include "check.h"

namespace {

using verletpp::parallel_count;
using verletpp::parallel_for;

// Each item of [0, n) visited once: every slot ends at 1.
bool visits_each_once(std::int64_t n, int threads) {
  std::vector<int> visits(static_cast<std::size_t>(n), 0);
  parallel_for(n, threads, [&](std::int64_t i) { ++visits[static_cast<std::size_t>(i)]; });
  for (int v : visits)
    if (v != 1) return false;
  return true;
}

std::int64_t sum_below(std::int64_t n, int threads) {
  return parallel_count(n, threads, [](std::int64_t i) { return i; });
}

}  // namespace

TEST(parallel_loops_visit_each_item_once) {
  verletpp::ParallelMinItemsScope every_loop(1);
  for (std::int64_t n : {0, 1, 2, 3, 17, 1000, 100003}) {
    CHECK(visits_each_once(n, 2));
    CHECK(sum_below(n, 2) == n * (n - 1) / 2);
  }
  // Back to back, as a substep's stages are: the workers stay awake between jobs.
  bool all = true;
  for (int job = 0; job < 5000; ++job) all = all && sum_below(64 + job % 7, 2) == (64 + job % 7) * (63 + job % 7) / 2;
  CHECK(all);
}

TEST(parallel_loops_run_after_the_workers_sleep) {
  verletpp::ParallelMinItemsScope every_loop(1);
  bool all = true;
  for (int job = 0; job < 40; ++job) {
    std::this_thread::sleep_for(std::chrono::milliseconds(3));  // longer than a worker waits awake
    all = all && visits_each_once(5000, 2);
  }
  CHECK(all);
}

TEST(parallel_loops_nest_and_run_from_two_threads) {
  verletpp::ParallelMinItemsScope every_loop(1);
  // A loop inside a loop's item runs inline (the team has one job at a time).
  std::atomic<std::int64_t> inner{0};
  parallel_for(64, 2, [&](std::int64_t) { inner += sum_below(100, 2); });
  CHECK(inner.load() == 64 * 4950);
  // Two threads, each stepping "its own world": whichever finds the team busy runs inline.
  std::atomic<int> wrong{0};
  auto worker = [&] {
    verletpp::ParallelMinItemsScope scope(1);
    for (int job = 0; job < 500; ++job)
      if (sum_below(2000, 2) != 2000 * 1999 / 2) ++wrong;
  };
  std::thread a(worker), b(worker);
  a.join();
  b.join();
  CHECK(wrong.load() == 0);
}
