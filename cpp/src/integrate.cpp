// Stage 1: position Verlet in displacement form.
#include <algorithm>

#include "lanes.h"
#include "parallel.h"
#include "stages.h"

namespace verletpp {

// x_{k+1} = x_k + (x_k - x_{k-1}) + g h^2 is the same recurrence as d_{k+1} = d_k + g h^2,
// x_{k+1} = x_k + d_{k+1}, with d carried exactly instead of recomputed from two large numbers.
// Four particles at a time in lanes, each lane doing the one-particle code's arithmetic, so
// the bits do not depend on where a particle falls in a block of four.
template <int D>
std::int64_t integrate(float* x, float* d, const float* w, const float* r, std::int64_t count, const Vec<D>& gravity_h2,
                       float damping_factor, int threads) {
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
  const std::int64_t quads = count / 4;
  std::int64_t fast = parallel_count(quads, threads, [&](std::int64_t q) -> std::int64_t {
    const std::int64_t first = 4 * q;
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
    const Lanes radius = Lanes::load(r + first);
    return count_bits((dynamic & (dot<D>(displacement, displacement) > radius * radius)).bits());
  }, std::max<std::size_t>(1, min_parallel_items(Work::Trivial) / 4));
  for (std::int64_t i = 4 * quads; i < count; ++i) fast += one(i);
  return fast;
}

template std::int64_t integrate<2>(float*, float*, const float*, const float*, std::int64_t, const Vec<2>&, float, int);
template std::int64_t integrate<3>(float*, float*, const float*, const float*, std::int64_t, const Vec<3>&, float, int);

}  // namespace verletpp
