#pragma once
// Parallel loops. Every parallel loop in the engine is either element-wise or over
// independent ranges, so results never depend on how many threads run it.
#include <algorithm>
#include <atomic>
#include <cstddef>
#include <cctype>
#include <cstdint>
#include <cstdlib>
#include <string>
#include <utility>

#ifdef _OPENMP
#include <omp.h>
#endif

namespace verletpp {

/// How much work a loop's items are, which sets the size below which it runs on one thread.
///   Heavy: ~50 ns an item (a particle's contact search).
///   Light: 3-10 ns (a constraint row's projection, copying a particle's state, a particle
///   against the colliders).
///   Trivial: ~1 ns (integrating, bounds), and the counting sort, four jobs in a row.
enum class Work { Heavy, Light, Trivial };

/// True under OMP_WAIT_POLICY=passive (shared machines, CI): the user asks that waiting
/// threads spare the cores, so the worker team sleeps sooner (worker_team.cpp).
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
/// The worker team stays awake between the jobs of a step under either wait policy, so the
/// sizes do not depend on it.
inline std::size_t min_parallel_items(Work work) {
  if (forced_min_parallel_items > 0) return forced_min_parallel_items;
  switch (work) {
    case Work::Heavy: return 1024;
    case Work::Light: return 4096;
    case Work::Trivial: break;
  }
  return 8192;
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

/// The engine's own worker threads (worker_team.cpp), shared by every world of the process.
/// A job is a number of chunks: the caller publishes it, takes chunks itself at once, and
/// waits only for the chunks another thread took, so a worker that wakes late or shares its
/// core with another program slows nothing but its own chunk. Chunks are fixed ranges of the
/// items, so no result depends on which thread ran one.
using ChunkCall = void (*)(void* context, std::int64_t chunk);
inline constexpr std::int64_t kMaxChunks = 4096;
int hardware_threads();
/// Runs call(context, c) for c in [0, chunks) on up to `threads` threads, the caller's
/// included, and never more than the machine's cores (a thread more would only wait for
/// one); false (nothing run) when it cannot: one thread, too many chunks, or the team busy
/// with another job. A throw from the caller's chunk comes back after the others finish.
bool run_chunks(int threads, std::int64_t chunks, ChunkCall call, void* context);

/// chunk(c) for c in [0, chunks) on up to `threads` threads; inline when the team is not there.
template <typename Chunk> inline void for_each_chunk(std::int64_t chunks, int threads, Chunk&& chunk) {
  auto call = [](void* context, std::int64_t c) { (*static_cast<Chunk*>(context))(c); };
  if (!run_chunks(threads, chunks, call, &chunk))
    for (std::int64_t c = 0; c < chunks; ++c) chunk(c);
}

/// Chunks for `count` items on `threads` threads: eight a thread, so that a thread that
/// starts late or is paused leaves little for the others to wait on; items that are big
/// themselves (a `min_items` of a few: columns of cells, groups, blocks) go one a chunk, as a
/// job's last chunk is what the caller waits for (a 100k 3D pour's search waited 0.4 ms a
/// frame on columns three to a chunk).
inline std::int64_t chunks_for(std::int64_t count, int threads, std::size_t min_items = 8) {
  if (min_items <= 4) return std::min(count, kMaxChunks);
  return std::min<std::int64_t>({count, 8 * static_cast<std::int64_t>(threads), kMaxChunks});
}

/// body(i) for i in [0, count), in contiguous chunks handed out to the threads as they come;
/// loops under `min_items` run inline (a job costs a microsecond or two even when the
/// workers are awake, most of a substep on a scene of a few hundred particles).
/// Items that are themselves big (columns of cells, blocks of particles) give `min_items`.
template <typename Body>
inline void parallel_for(std::int64_t count, int threads, Body&& body, std::size_t min_items) {
  const int nt = threads_for(static_cast<std::size_t>(count), threads, min_items);
  if (nt == 1) {
    for (std::int64_t i = 0; i < count; ++i) body(i);
    return;
  }
  const std::int64_t chunks = chunks_for(count, nt, min_items);
  for_each_chunk(chunks, nt, [&](std::int64_t c) {
    for (std::int64_t i = count * c / chunks, end = count * (c + 1) / chunks; i < end; ++i) body(i);
  });
}

template <typename Body>
inline void parallel_for(std::int64_t count, int threads, Body&& body, Work work = Work::Light) {
  parallel_for(count, threads, std::forward<Body>(body), min_parallel_items(work));
}

/// The sum of body(i) (an integer count: any order gives the same sum) over [0, count), as
/// parallel_for. Items that are themselves big (columns of cells) lower `min_items`.
template <typename Body>
inline std::int64_t parallel_count(std::int64_t count, int threads, Body&& body,
                                   std::size_t min_items = min_parallel_items(Work::Light)) {
  const int nt = threads_for(static_cast<std::size_t>(count), threads, min_items);
  std::int64_t total = 0;
  if (nt == 1) {
    for (std::int64_t i = 0; i < count; ++i) total += body(i);
    return total;
  }
  std::atomic<std::int64_t> sum{0};
  const std::int64_t chunks = chunks_for(count, nt, min_items);
  for_each_chunk(chunks, nt, [&](std::int64_t c) {
    std::int64_t part = 0;
    for (std::int64_t i = count * c / chunks, end = count * (c + 1) / chunks; i < end; ++i) part += body(i);
    sum.fetch_add(part, std::memory_order_relaxed);
  });
  return sum.load(std::memory_order_relaxed);
}

}  // namespace verletpp
