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
                       float damping_factor, int threads, const OutrunCheck<D>* check) {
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
  // Slots first..first + 3; the new positions and the dynamic mask go to `then`.
  auto four = [&](std::int64_t first, auto&& then) VERLETPP_ALWAYS_INLINE_LAMBDA -> std::int64_t {
    Lanes displacement[D], position[D];
    load_next_rows<D>(d + D * first, displacement);
    load_next_rows<D>(x + D * first, position);
    const Mask dynamic = Lanes::load(w + first) > zero;
    for (int k = 0; k < D; ++k) {
      displacement[k] = select(dynamic, damping * displacement[k] + gravity[k], displacement[k]);
      position[k] = position[k] + displacement[k];
    }
    store_next_rows<D>(d + D * first, displacement);
    store_next_rows<D>(x + D * first, position);
    then(position, dynamic);
    const Lanes radius = Lanes::load(r + first);
    return count_bits((dynamic & (dot<D>(displacement, displacement) > radius * radius)).bits());
  };
  if (check) {
    // With the patch's check, by its blocks (each block's marks come out in slot order).
    constexpr std::int64_t kSlots = OutrunBlock<D>::kSlots;
    const std::int64_t blocks = (count + kSlots - 1) / kSlots;
    if (check->blocks->size() < static_cast<std::size_t>(blocks)) check->blocks->resize(blocks);
    return parallel_count(blocks, threads, [&](std::int64_t b) -> std::int64_t {
      OutrunBlock<D>& block = (*check->blocks)[b];
      start_block(block);
      OutrunLanes<D> lanes(check->common);
      const std::int64_t end = std::min(count, (b + 1) * kSlots);
      std::int64_t fast = 0, k = b * kSlots;
      for (; k + 4 <= end; k += 4)
        fast += four(k, [&](const Lanes (&at)[D], Mask dynamic) VERLETPP_ALWAYS_INLINE_LAMBDA {
          lanes.check_four(*check, k, at, dynamic, block);
        });
      lanes.done(block);
      for (; k < end; ++k) {
        fast += one(k);
        check_one<D>(*check, k, Vec<D>(row<D>(x, k)), w[k] > 0.0f, block);
      }
      return fast;
    }, std::max<std::size_t>(1, min_parallel_items(Work::Trivial) / kSlots));
  }
  const std::int64_t quads = count / 4;
  std::int64_t fast = parallel_count(quads, threads, [&](std::int64_t q) -> std::int64_t {
    return four(4 * q, [](const Lanes (&)[D], Mask) VERLETPP_ALWAYS_INLINE_LAMBDA {});
  }, std::max<std::size_t>(1, min_parallel_items(Work::Trivial) / 4));
  for (std::int64_t i = 4 * quads; i < count; ++i) fast += one(i);
  return fast;
}

template std::int64_t integrate<2>(float*, float*, const float*, const float*, std::int64_t, const Vec<2>&, float, int,
                                   const OutrunCheck<2>*);
template std::int64_t integrate<3>(float*, float*, const float*, const float*, std::int64_t, const Vec<3>&, float, int,
                                   const OutrunCheck<3>*);

}  // namespace verletpp
