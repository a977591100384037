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

/// Below this many items a loop runs on one thread: spawning costs more than it saves.
constexpr std::size_t kParallelMinItems = 4096;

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

/// body(i) for i in [0, count), split in contiguous static ranges. Small loops run inline:
/// entering an OpenMP region costs about a microsecond even with one thread, which is most
/// of a substep on a scene of a few hundred particles.
template <typename Body> inline void parallel_for(std::int64_t count, int threads, Body&& body) {
  const int nt = threads_for(static_cast<std::size_t>(count), threads);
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
                                   std::size_t min_items = kParallelMinItems) {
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
