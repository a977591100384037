// Broadphase: counting sort of particles into a uniform grid over their bounding box.
#include <cmath>
#include <limits>
#include <stdexcept>

#include "parallel.h"
#include "verletpp/broadphase_grid.h"

namespace verletpp {
namespace {

// Headroom on the cell edge: cell coordinates are rounded, and a pair at exactly one
// diameter must never land two cells apart.
constexpr double kCellMargin = 1.0 + 1e-4;

// One pass over all axes; min and max are exact, so the reduction order cannot change the result.
template <int D> void bounding_box(const float* x, std::int64_t n, int threads, Vec<D>& lo, Vec<D>& hi) {
  float a[D], b[D];
  for (int k = 0; k < D; ++k) a[k] = std::numeric_limits<float>::infinity(), b[k] = -a[k];
  const int nt = threads_for(static_cast<std::size_t>(n), threads, min_parallel_items(Work::Trivial));
  if (nt == 1) {
    for (std::int64_t i = 0; i < n; ++i)
      for (int k = 0; k < D; ++k) a[k] = std::min(a[k], x[i * D + k]), b[k] = std::max(b[k], x[i * D + k]);
  } else {
#pragma omp parallel for schedule(static) reduction(min : a[:D]) reduction(max : b[:D]) num_threads(nt)
    for (std::int64_t i = 0; i < n; ++i)
      for (int k = 0; k < D; ++k) a[k] = std::min(a[k], x[i * D + k]), b[k] = std::max(b[k], x[i * D + k]);
  }
  for (int k = 0; k < D; ++k) lo[k] = a[k], hi[k] = b[k];
}

}  // namespace

template <int D>
void build_grid(Grid<D>& grid, const float* position, std::size_t count, float min_cell_size,
                float requested, int threads) {
  const std::int64_t n = static_cast<std::int64_t>(count);
  Vec<D> lo = Vec<D>::Zero(), hi = Vec<D>::Zero();
  if (n > 0) bounding_box<D>(position, n, threads, lo, hi);

  // step() refuses non-finite positions; one can still arise inside a step (a huge dt, a
  // diverging constraint), and no cell size would then make the count fit.
  for (int k = 0; k < D; ++k)
    if (!std::isfinite(lo[k]) || !std::isfinite(hi[k]))
      throw std::runtime_error("a particle position is not finite (a step with a huge dt, or a diverging "
                               "constraint); stepping stopped there");
  double cell = std::max<double>(min_cell_size, requested) * kCellMargin;
  if (!(cell > 0.0)) cell = 1.0;
  // Grow the cell until the count fits the cap: coarser cells are still correct.
  const double cap = std::max<double>(64.0, 2.0 * static_cast<double>(n));
  for (;;) {
    double cells = 1.0;
    for (int k = 0; k < D; ++k) cells *= std::floor((double(hi[k]) - double(lo[k])) / cell) + 1.0;
    if (cells <= cap) break;
    cell *= std::pow(cells / cap, 1.0 / D) * 1.001;
  }
  grid.origin = lo;
  grid.cell_size = static_cast<float>(cell);
  grid.inverse_cell = static_cast<float>(1.0 / cell);
  grid.cell_count = 1;
  for (int k = 0; k < D; ++k) {
    grid.dims[k] = static_cast<std::int32_t>(std::floor((double(hi[k]) - double(lo[k])) / cell)) + 1;
    grid.cell_count *= grid.dims[k];
  }
  const std::int64_t cells = grid.cell_count;
  const double inverse = 1.0 / cell;

  const int nt = threads_for(count, threads, min_parallel_items(Work::Trivial));
  grid.sorted.resize(count);
  grid.cell_begin.assign(static_cast<std::size_t>(cells) + 1, 0);
  // Computed again in the fill rather than kept (4 bytes per particle less).
  auto cell_index = [&](std::int64_t i) {
    std::int64_t c = 0;
    for (int k = 0; k < D; ++k) {
      std::int64_t q = static_cast<std::int64_t>((double(position[i * D + k]) - double(lo[k])) * inverse);
      q = std::min<std::int64_t>(std::max<std::int64_t>(q, 0), grid.dims[k] - 1);
      c = c * grid.dims[k] + q;
    }
    return static_cast<std::uint32_t>(c);
  };
  if (nt == 1) {
    // Serial counting sort without a histogram of its own (8 bytes per particle less):
    // count into cell_begin[c + 1], scan, then fill each cell from its end walking the rows
    // backwards, which keeps rows ascending inside a cell (the parallel sort's order) and
    // leaves each cell's start one entry up.
    std::vector<std::uint32_t>().swap(grid.thread_counts);
    std::uint32_t* begin = grid.cell_begin.data();
    for (std::int64_t i = 0; i < n; ++i) ++begin[cell_index(i) + 1];
    for (std::int64_t c = 0; c < cells; ++c) begin[c + 1] += begin[c];
    for (std::int64_t i = n - 1; i >= 0; --i) grid.sorted[--begin[cell_index(i) + 1]] = static_cast<std::uint32_t>(i);
    for (std::int64_t c = 0; c < cells; ++c) begin[c] = begin[c + 1];
    begin[cells] = static_cast<std::uint32_t>(n);
    return;
  }
  grid.thread_counts.assign(static_cast<std::size_t>(cells) * nt, 0);
  std::vector<std::uint64_t> block_start(static_cast<std::size_t>(nt) + 1, 0);

  // Stable parallel counting sort: thread t owns particles [begin_t, end_t) and counts them
  // into its own histogram; slots are then laid out cell by cell, thread by thread, so the
  // order (cell, then row) is the same for any number of threads.
  auto sort = [&](const int t, const int team) {
    const std::int64_t begin = n * t / team, end = n * (t + 1) / team;
    std::uint32_t* counts = grid.thread_counts.data() + static_cast<std::size_t>(cells) * t;
    for (std::int64_t i = begin; i < end; ++i) ++counts[cell_index(i)];
#pragma omp barrier
    // Exclusive scan over (cell, thread), in blocks of cells: each thread sums its block,
    // then offsets it by the totals of the blocks before it.
    const std::int64_t cb = cells * t / team, ce = cells * (t + 1) / team;
    std::uint64_t block_total = 0;
    for (std::int64_t c = cb; c < ce; ++c)
      for (int u = 0; u < team; ++u) block_total += grid.thread_counts[static_cast<std::size_t>(cells) * u + c];
    block_start[t + 1] = block_total;
#pragma omp barrier
#pragma omp single
    for (int u = 0; u < team; ++u) block_start[u + 1] += block_start[u];
    std::uint64_t running = block_start[t];
    for (std::int64_t c = cb; c < ce; ++c) {
      grid.cell_begin[static_cast<std::size_t>(c)] = static_cast<std::uint32_t>(running);
      for (int u = 0; u < team; ++u) {
        std::uint32_t& slot = grid.thread_counts[static_cast<std::size_t>(cells) * u + c];
        const std::uint32_t here = slot;
        slot = static_cast<std::uint32_t>(running);
        running += here;
      }
    }
#pragma omp barrier
    for (std::int64_t i = begin; i < end; ++i) grid.sorted[counts[cell_index(i)]++] = static_cast<std::uint32_t>(i);
  };
#pragma omp parallel num_threads(nt)
  {
#ifdef _OPENMP
    sort(omp_get_thread_num(), omp_get_num_threads());
#else
    sort(0, 1);
#endif
  }
  grid.cell_begin[static_cast<std::size_t>(cells)] = static_cast<std::uint32_t>(n);
}

template void build_grid<2>(Grid<2>&, const float*, std::size_t, float, float, int);
template void build_grid<3>(Grid<3>&, const float*, std::size_t, float, float, int);

}  // namespace verletpp
