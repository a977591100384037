#pragma once
// Colouring of constraint rows for parallel Gauss-Seidel, shared by every coloured type.
#include <cstdint>
#include <vector>

#include "parallel.h"
#include "verletpp/constraints.h"

namespace verletpp {

// Greedy colouring in row order: a row takes the lowest colour that none of its particles
// has used yet. Chains need 2 colours, cloth about 8. Rows past 63 colours all go to one
// last colour that is solved serially.
constexpr int kMaxColours = 64;

/// Colours `count` rows of `arity` particles each; particle(k, j) is row k's j-th particle.
template <typename ParticleOf>
void colour_rows(ColouredOrder& out, std::size_t count, int arity, std::size_t particle_count, ParticleOf particle) {
  std::vector<std::uint64_t> used(particle_count, 0);
  std::vector<std::int32_t> colour_of(count);
  std::vector<std::int32_t> per_colour(kMaxColours, 0);
  for (std::size_t k = 0; k < count; ++k) {
    std::uint64_t taken = 0;
    for (int j = 0; j < arity; ++j) taken |= used[particle(k, j)];
    int chosen = kMaxColours - 1;
    for (int col = 0; col < kMaxColours - 1; ++col)
      if (!(taken & (std::uint64_t{1} << col))) {
        chosen = col;
        break;
      }
    colour_of[k] = chosen;
    ++per_colour[chosen];
    if (chosen < kMaxColours - 1)
      for (int j = 0; j < arity; ++j) used[particle(k, j)] |= std::uint64_t{1} << chosen;
  }
  out.colour_begin.assign(kMaxColours + 1, 0);
  for (int col = 0; col < kMaxColours; ++col) out.colour_begin[col + 1] = out.colour_begin[col] + per_colour[col];
  std::vector<std::int32_t> next(out.colour_begin.begin(), out.colour_begin.end() - 1);
  out.order.resize(count);
  for (std::size_t k = 0; k < count; ++k) out.order[next[colour_of[k]]++] = static_cast<std::int32_t>(k);
  out.dirty = false;
}

/// for_each_coloured four slots at a time: four(s) for slots s..s+3 of one colour (rows
/// with no particle in common), one(s) for a colour's last few and for the overflow colour.
/// A colour takes threads from as many rows as a Light loop: much smaller colours (a cloth's
/// few hundred rows) made hundreds of short jobs a frame, and 2 threads lost to 1 whenever
/// another program held a core.
template <typename Four, typename One>
void for_each_coloured_four(const ColouredOrder& order, int threads, Four&& four, One&& one) {
  // Colours fill from the lowest, so the first colour that starts at the end is past the
  // last used one (chains use 2 of the 64; each empty colour would still cost a loop setup).
  const std::int64_t total = order.colour_begin[kMaxColours];
  for (int col = 0; col < kMaxColours; ++col) {
    const std::int64_t begin = order.colour_begin[col], end = order.colour_begin[col + 1];
    if (begin == total) break;
    // The overflow colour may share particles between rows: it always runs serially.
    if (col == kMaxColours - 1) {
      for (std::int64_t s = begin; s < end; ++s) one(s);
      continue;
    }
    parallel_for((end - begin + 3) / 4, threads, [&](std::int64_t k) {
      const std::int64_t s = begin + 4 * k;
      if (s + 4 <= end)
        four(s);
      else
        for (std::int64_t t = s; t < end; ++t) one(t);
    }, min_parallel_items(Work::Light) / 4);
  }
}

/// solve(s) for every slot s of the solve order (row order.order[s]), colour after colour;
/// the slots of one colour may run in parallel.
template <typename Solve> void for_each_coloured(const ColouredOrder& order, int threads, Solve&& solve) {
  for_each_coloured_four(order, threads, [&](std::int64_t s) {
    for (std::int64_t t = s; t < s + 4; ++t) solve(t);
  }, solve);
}

}  // namespace verletpp
