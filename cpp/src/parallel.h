#pragma once
// OpenMP helpers. Every parallel loop in the engine is either element-wise or over
// independent ranges, so results never depend on how many threads run it.
#include <algorithm>
#include <cstddef>
#include <cctype>
#include <cstdint>
#include <cstdlib>
#include <string>

#ifdef _OPENMP
#include <omp.h>
#endif

namespace verletpp {

/// How much work a loop's items are, which sets the size below which it runs on one thread.
///   Heavy: ~50 ns an item (a particle's contact search).
///   Light: 3-10 ns (a constraint row's projection, copying a particle's state, a particle
///   against the colliders).
///   Trivial: ~1 ns (integrating, bounds), and the counting sort, whose three barriers
///   cost as much as a region each.
enum class Work { Heavy, Light, Trivial };

/// True when OpenMP threads sleep while they wait (OMP_WAIT_POLICY=passive, as on shared
/// machines and in CI). Waking a team then costs 50-60 us instead of a microsecond or two
/// (measured on the 2-core CI machine: with the spinning sizes, 2 threads were slower than
/// 1 at 10k particles), so loops need several times more work to gain from a second thread.
inline bool passive_waits() {
  static const bool passive = [] {
    const char* policy = std::getenv("OMP_WAIT_POLICY");
    if (!policy) return false;
    std::string text(policy);
    for (char& c : text) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
    return text == "passive";
  }();
  return passive;
}

/// WorldSettings::parallel_min_items of the world stepping on this thread (0 = automatic);
/// World::step sets it for its duration (ParallelMinItemsScope).
inline thread_local std::size_t forced_min_parallel_items = 0;

struct ParallelMinItemsScope {
  explicit ParallelMinItemsScope(int items) : saved(forced_min_parallel_items) {
    forced_min_parallel_items = static_cast<std::size_t>(items);
  }
  ~ParallelMinItemsScope() { forced_min_parallel_items = saved; }
  std::size_t saved;
};

/// Items below which a loop of this work runs inline (thread counts never change results).
inline std::size_t min_parallel_items(Work work) {
  if (forced_min_parallel_items > 0) return forced_min_parallel_items;
  const bool passive = passive_waits();
  switch (work) {
    case Work::Heavy: return passive ? 32768 : 4096;
    case Work::Light: return passive ? 65536 : 16384;
    case Work::Trivial: break;
  }
  return passive ? 262144 : 65536;
}

inline int available_threads() {
#ifdef _OPENMP
  return omp_get_max_threads();
#else
  return 1;
#endif
}

/// Set on a thread while it steps one world of a batch (batch.cpp): the batch is parallel
/// over worlds, so every loop inside a world runs inline.
inline thread_local bool inside_batch = false;

/// Threads worth using for `items` items when `threads` are allowed.
inline int threads_for(std::size_t items, int threads, std::size_t min_items) {
  if (items < min_items || inside_batch) return 1;
  return std::max(1, threads);
}

/// body(i) for i in [0, count), split in contiguous static ranges; loops under `min_items`
/// run inline (entering an OpenMP region costs a microsecond even with one thread, most of
/// a substep on a scene of a few hundred particles).
template <typename Body>
inline void parallel_for(std::int64_t count, int threads, Body&& body, Work work = Work::Light) {
  const std::size_t min_items = min_parallel_items(work);
  const int nt = threads_for(static_cast<std::size_t>(count), threads, min_items);
  if (nt == 1) {
    for (std::int64_t i = 0; i < count; ++i) body(i);
    return;
  }
#pragma omp parallel for schedule(static) num_threads(nt)
  for (std::int64_t i = 0; i < count; ++i) body(i);
}

/// The sum of body(i) (an integer count) over [0, count), as parallel_for. Items that are
/// themselves big (columns of cells) lower `min_items`.
template <typename Body>
inline std::int64_t parallel_count(std::int64_t count, int threads, Body&& body,
                                   std::size_t min_items = min_parallel_items(Work::Light)) {
  const int nt = threads_for(static_cast<std::size_t>(count), threads, min_items);
  std::int64_t total = 0;
  if (nt == 1) {
    for (std::int64_t i = 0; i < count; ++i) total += body(i);
    return total;
  }
#pragma omp parallel for schedule(static) reduction(+ : total) num_threads(nt)
  for (std::int64_t i = 0; i < count; ++i) total += body(i);
  return total;
}

}  // namespace verletpp
