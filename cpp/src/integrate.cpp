// Stage 1: position Verlet in displacement form.
#include "parallel.h"
#include "stages.h"

namespace verletpp {

// x_{k+1} = x_k + (x_k - x_{k-1}) + g h^2 is the same recurrence as d_{k+1} = d_k + g h^2,
// x_{k+1} = x_k + d_{k+1}, with d carried exactly instead of recomputed from two large numbers.
template <int D>
std::int64_t integrate(float* x, float* d, const float* w, const float* r, std::int64_t count, const Vec<D>& gravity_h2,
                       float damping_factor, int threads) {
  return parallel_count(count, threads, [&](std::int64_t i) -> std::int64_t {
    auto displacement = row<D>(d, i);
    const bool dynamic = w[i] > 0.0f;
    if (dynamic) displacement = damping_factor * displacement + gravity_h2;
    row<D>(x, i) += displacement;
    return dynamic && displacement.squaredNorm() > r[i] * r[i];
  }, min_parallel_items(Work::Trivial));
}

template std::int64_t integrate<2>(float*, float*, const float*, const float*, std::int64_t, const Vec<2>&, float, int);
template std::int64_t integrate<3>(float*, float*, const float*, const float*, std::int64_t, const Vec<3>&, float, int);

}  // namespace verletpp
