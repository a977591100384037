// Stage 1: position Verlet in displacement form.
#include <algorithm>

#include "lanes.h"
#include "outrun_check.h"
#include "parallel.h"
#include "stages.h"

namespace verletpp {

// x_{k+1} = x_k + (x_k - x_{k-1}) + g h^2 is the same recurrence as d_{k+1} = d_k + g h^2,
// x_{k+1} = x_k + d_{k+1}, with d carried exactly instead of recomputed from two large numbers.
// Four particles at a time in lanes, each lane doing the one-particle code's arithmetic, so
// the bits do not depend on where a particle falls in a block of four.
template <int D>
std::int64_t integrate(float* x, float* d, const float* w, const float* r, std::int64_t count, const Vec<D>& gravity_h2,
                       float damping_factor, int threads, const OutrunCheck<D>* check, const std::uint8_t* moving_fours) {
  auto one = [&](std::int64_t i) -> std::int64_t {
    auto displacement = row<D>(d, i);
    const bool dynamic = w[i] > 0.0f;
    if (dynamic) displacement = damping_factor * displacement + gravity_h2;
    row<D>(x, i) += displacement;
    return dynamic && displacement.squaredNorm() > r[i] * r[i];
  };
  const Lanes damping = Lanes::all(damping_factor), zero = Lanes::all(0.0f);
  Lanes gravity[D];
  for (int k = 0; k < D; ++k) gravity[k] = Lanes::all(gravity_h2[k]);
  // Slots first..first + 3, their new positions to `position` and the dynamic ones to `dynamic`.
  auto four = [&](std::int64_t first, Lanes (&position)[D], Mask& dynamic) VERLETPP_ALWAYS_INLINE_LAMBDA -> std::int64_t {
    Lanes displacement[D];
    load_next_rows<D>(d + D * first, displacement);
    load_next_rows<D>(x + D * first, position);
    dynamic = Lanes::load(w + first) > zero;
    for (int k = 0; k < D; ++k) {
      displacement[k] = select(dynamic, damping * displacement[k] + gravity[k], displacement[k]);
      position[k] = position[k] + displacement[k];
    }
    store_next_rows<D>(d + D * first, displacement);
    store_next_rows<D>(x + D * first, position);
    const Lanes radius = Lanes::load(r + first);
    return count_bits((dynamic & (dot<D>(displacement, displacement) > radius * radius)).bits());
  };
  if (check) {
    // With the patch's check, by its blocks (each block's marks come out in slot order).
    // A four of sleepers is held still at its origins (inverse mass and displacement zero),
    // so the check would find each one's offset from the common motion to be -common,
    // count none dynamic and add zeros to the sums: it is passed over unless a skin is
    // shorter than the common motion (then it would be marked).
    Lanes held_offset[D];
    for (int k = 0; k < D; ++k) held_offset[k] = Lanes::all(0.0f) - Lanes::all(check->common[k]);
    const Lanes held_distance = dot<D>(held_offset, held_offset);
    auto held = [&](std::int64_t k) VERLETPP_ALWAYS_INLINE_LAMBDA {
      if (moving_fours[k / 4]) return false;
      const Lanes s = Lanes::load(check->skin + k);
      return (s * s >= held_distance).bits() == 0xF;
    };
    const std::int64_t blocks = outrun_blocks_for(*check, count);
    return parallel_count(blocks, threads, [&](std::int64_t b) -> std::int64_t {
      std::int64_t fast = 0;
      auto four_here = [&](std::int64_t k, Lanes (&at)[D]) VERLETPP_ALWAYS_INLINE_LAMBDA {
        Mask dynamic;
        fast += four(k, at, dynamic);
        return dynamic;
      };
      auto one_here = [&](std::int64_t k, Vec<D>& at) {
        fast += one(k);
        at = row<D>(x, k);
        return w[k] > 0.0f;
      };
      if (moving_fours)
        check_block<D>(*check, b, count, four_here, one_here, held);
      else
        check_block<D>(*check, b, count, four_here, one_here);
      return fast;
    }, std::max<std::size_t>(1, min_parallel_items(Work::Trivial) / OutrunBlock<D>::kSlots));
  }
  const std::int64_t quads = count / 4;
  std::int64_t fast = parallel_count(quads, threads, [&](std::int64_t q) -> std::int64_t {
    if (moving_fours && !moving_fours[q]) return 0;  // sleepers, held still
    Lanes position[D];
    Mask dynamic;
    return four(4 * q, position, dynamic);
  }, std::max<std::size_t>(1, min_parallel_items(Work::Trivial) / 4));
  for (std::int64_t i = 4 * quads; i < count; ++i) fast += one(i);
  return fast;
}

template std::int64_t integrate<2>(float*, float*, const float*, const float*, std::int64_t, const Vec<2>&, float, int,
                                   const OutrunCheck<2>*, const std::uint8_t*);
template std::int64_t integrate<3>(float*, float*, const float*, const float*, std::int64_t, const Vec<3>&, float, int,
                                   const OutrunCheck<3>*, const std::uint8_t*);

}  // namespace verletpp
