// Broadphase: counting sort of particles into a uniform grid over their bounding box.
#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <vector>

#include "lanes.h"  // VERLETPP_LANES_SSE2
#include "parallel.h"
#include "verletpp/broadphase_grid.h"

namespace verletpp {
namespace {

// Headroom on the cell edge: cell coordinates are rounded, and a pair at exactly one
// diameter must never land two cells apart.
constexpr double kCellMargin = 1.0 + 1e-4;

// One pass over all axes, in chunks; min and max are exact, so the order of the chunks
// cannot change the result.
template <int D> void bounding_box(const float* x, std::int64_t n, int threads, Vec<D>& lo, Vec<D>& hi) {
  const int nt = threads_for(static_cast<std::size_t>(n), threads, min_parallel_items(Work::Trivial));
  const std::int64_t chunks = nt == 1 ? 1 : chunks_for(n, nt);
  std::vector<float> bounds(static_cast<std::size_t>(chunks) * 2 * D);
  for_each_chunk(chunks, nt, [&](std::int64_t c) {
    // In locals, written once: the running bounds in `bounds` would be stored and loaded
    // again for every particle (x may alias them).
    float a[D], b[D];
    for (int k = 0; k < D; ++k) a[k] = std::numeric_limits<float>::infinity(), b[k] = -a[k];
    for (std::int64_t i = n * c / chunks, end = n * (c + 1) / chunks; i < end; ++i)
      for (int k = 0; k < D; ++k) a[k] = std::min(a[k], x[i * D + k]), b[k] = std::max(b[k], x[i * D + k]);
    std::copy(a, a + D, bounds.data() + c * 2 * D);
    std::copy(b, b + D, bounds.data() + c * 2 * D + D);
  });
  for (int k = 0; k < D; ++k) lo[k] = std::numeric_limits<float>::infinity(), hi[k] = -lo[k];
  for (std::int64_t c = 0; c < chunks; ++c)
    for (int k = 0; k < D; ++k)
      lo[k] = std::min(lo[k], bounds[c * 2 * D + k]), hi[k] = std::max(hi[k], bounds[c * 2 * D + D + k]);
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
  // Computed again in the fill rather than kept (4 bytes per particle less). Each
  // coordinate lies in the bounding box, so q fits 32 bits before the clamp.
  // The lambdas hold copies, and each loop a copy of its own: the loops store through
  // uint32_t pointers, which may alias the SIMD types (may_alias) and whatever a reference
  // reaches, so GCC reloaded every constant and the position pointer in every iteration
  // (360 particles in 340 cells took 8.4 us, now 2.2; 10,000 took 220 us, now 57).
  const Eigen::Matrix<std::int32_t, D, 1> dims = grid.dims;
  auto cell_coordinate = [=](std::int64_t i, int k) {
    return static_cast<std::int64_t>((double(position[i * D + k]) - double(lo[k])) * inverse);
  };
#if VERLETPP_LANES_SSE2
  // x and y as two doubles at once, with the same operations (and truncation) as above.
  const __m128d lo_xy = _mm_setr_pd(double(lo[0]), double(lo[1])), inverse_xy = _mm_set1_pd(inverse);
  const __m128i top_xy = _mm_setr_epi32(grid.dims[0] - 1, grid.dims[1] - 1, 0, 0), none = _mm_setzero_si128();
#endif
  auto cell_index = [=](std::int64_t i) {
    std::int64_t c = 0;
    int k = 0;
#if VERLETPP_LANES_SSE2
    const __m128 xy = _mm_loadl_pi(_mm_setzero_ps(), reinterpret_cast<const __m64*>(position + i * D));  // as load_rows
    __m128i q = _mm_cvttpd_epi32(_mm_mul_pd(_mm_sub_pd(_mm_cvtps_pd(xy), lo_xy), inverse_xy));
    q = _mm_and_si128(q, _mm_cmpgt_epi32(q, none));  // max(q, 0)
    const __m128i over = _mm_cmpgt_epi32(q, top_xy);
    q = _mm_or_si128(_mm_and_si128(over, top_xy), _mm_andnot_si128(over, q));  // min(q, dims - 1)
    c = std::int64_t{_mm_cvtsi128_si32(q)} * dims[1] + _mm_cvtsi128_si32(_mm_srli_si128(q, 4));
    k = 2;
#endif
    for (; k < D; ++k) {
      const std::int64_t q = std::min<std::int64_t>(std::max<std::int64_t>(cell_coordinate(i, k), 0), dims[k] - 1);
      c = c * dims[k] + q;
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
    std::uint32_t* sorted = grid.sorted.data();
    const auto cell_of = cell_index;
    for (std::int64_t i = 0; i < n; ++i) ++begin[cell_of(i) + 1];
    for (std::int64_t c = 0; c < cells; ++c) begin[c + 1] += begin[c];
    for (std::int64_t i = n - 1; i >= 0; --i) sorted[--begin[cell_of(i) + 1]] = static_cast<std::uint32_t>(i);
    for (std::int64_t c = 0; c < cells; ++c) begin[c] = begin[c + 1];
    begin[cells] = static_cast<std::uint32_t>(n);
    return;
  }
  grid.thread_counts.assign(static_cast<std::size_t>(cells) * nt, 0);
  std::vector<std::uint64_t> block_start(static_cast<std::size_t>(nt) + 1, 0);

  // Stable parallel counting sort in `team` blocks of rows: each block counts its rows into
  // its own histogram; slots are then laid out cell by cell, block by block, so the order
  // (cell, then row) is the same for any number of blocks. Each phase is one job.
  const int team = nt;
  auto block_counts = [&](std::int64_t t) { return grid.thread_counts.data() + static_cast<std::size_t>(cells) * t; };
  for_each_chunk(team, nt, [&](std::int64_t t) {
    std::uint32_t* counts = block_counts(t);
    const auto cell_of = cell_index;
    for (std::int64_t i = n * t / team, end = n * (t + 1) / team; i < end; ++i) ++counts[cell_of(i)];
  });
  // Exclusive scan over (cell, block), in blocks of cells: each sums its cells, then offsets
  // them by the totals of the cell blocks before it.
  for_each_chunk(team, nt, [&](std::int64_t t) {
    std::uint64_t block_total = 0;
    for (std::int64_t c = cells * t / team, ce = cells * (t + 1) / team; c < ce; ++c)
      for (int u = 0; u < team; ++u) block_total += block_counts(u)[c];
    block_start[t + 1] = block_total;
  });
  for (int u = 0; u < team; ++u) block_start[u + 1] += block_start[u];
  for_each_chunk(team, nt, [&](std::int64_t t) {
    std::uint64_t running = block_start[t];
    for (std::int64_t c = cells * t / team, ce = cells * (t + 1) / team; c < ce; ++c) {
      grid.cell_begin[static_cast<std::size_t>(c)] = static_cast<std::uint32_t>(running);
      for (int u = 0; u < team; ++u) {
        std::uint32_t& slot = block_counts(u)[c];
        const std::uint32_t here = slot;
        slot = static_cast<std::uint32_t>(running);
        running += here;
      }
    }
  });
  for_each_chunk(team, nt, [&](std::int64_t t) {
    std::uint32_t* counts = block_counts(t);
    std::uint32_t* sorted = grid.sorted.data();
    const auto cell_of = cell_index;
    for (std::int64_t i = n * t / team, end = n * (t + 1) / team; i < end; ++i)
      sorted[counts[cell_of(i)]++] = static_cast<std::uint32_t>(i);
  });
  grid.cell_begin[static_cast<std::size_t>(cells)] = static_cast<std::uint32_t>(n);
}

template void build_grid<2>(Grid<2>&, const float*, std::size_t, float, float, int);
template void build_grid<3>(Grid<3>&, const float*, std::size_t, float, float, int);

}  // namespace verletpp
