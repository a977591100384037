#pragma once
// OpenMP helpers. Every parallel loop in the engine is either element-wise or over
// independent ranges, so results never depend on how many threads run it.
#include <algorithm>
#include <cstddef>
#include <cstdint>

#ifdef _OPENMP
#include <omp.h>
#endif

namespace verletpp {

/// Below these sizes a loop runs on one thread. Waking a team costs about a microsecond
/// with spinning waits but 50-60 us with OMP_WAIT_POLICY=passive (measured on the 2-core
/// CI machine: 8 substeps x 7 regions made 2 threads slower than 1 at 10k particles), so a
/// loop goes parallel only when its serial time is several times that.
/// Heavy items (~50 ns: a particle's contact search, a column of cells):
constexpr std::size_t kParallelMinItems = 4096;
/// Light items (3-10 ns: copying a particle's state, a particle against the colliders):
constexpr std::size_t kParallelMinLightItems = 65536;
/// Trivial items (~1 ns: integrating, bounds) and the counting sort, whose three barriers
/// cost as much as a region each:
constexpr std::size_t kParallelMinTrivialItems = 262144;

inline int available_threads() {
#ifdef _OPENMP
  return omp_get_max_threads();
#else
  return 1;
#endif
}

/// Threads worth using for `items` items when `threads` are allowed.
inline int threads_for(std::size_t items, int threads, std::size_t min_items = kParallelMinItems) {
  if (items < min_items) return 1;
  return std::max(1, threads);
}

/// body(i) for i in [0, count), split in contiguous static ranges; loops under `min_items`
/// run inline (entering an OpenMP region costs a microsecond even with one thread, most of
/// a substep on a scene of a few hundred particles).
template <typename Body>
inline void parallel_for(std::int64_t count, int threads, Body&& body, std::size_t min_items = kParallelMinLightItems) {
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
                                   std::size_t min_items = kParallelMinLightItems) {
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
