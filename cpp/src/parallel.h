#pragma once
// OpenMP helpers. Every parallel loop in the engine is either element-wise or over
// independent ranges, so results never depend on how many threads run it.
#include <algorithm>
#include <cstddef>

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
inline int threads_for(std::size_t items, int threads) {
  if (items < kParallelMinItems) return 1;
  return std::max(1, threads);
}

}  // namespace verletpp
