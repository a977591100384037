// Stage 1: position Verlet in displacement form.
#include "parallel.h"
#include "stages.h"

namespace verletpp {

// x_{k+1} = x_k + (x_k - x_{k-1}) + g h^2 is the same recurrence as d_{k+1} = d_k + g h^2,
// x_{k+1} = x_k + d_{k+1}, with d carried exactly instead of recomputed from two large numbers.
template <int D>
void integrate(Particles<D>& particles, const Vec<D>& gravity_h2, float damping_factor, int threads) {
  const std::int64_t count = static_cast<std::int64_t>(particles.size());
  float* x = particles.position.data();
  float* d = particles.displacement.data();
  const float* w = particles.inverse_mass.data();
  parallel_for(count, threads, [&](std::int64_t i) {
    auto displacement = row<D>(d, i);
    if (w[i] > 0.0f) displacement = damping_factor * displacement + gravity_h2;
    row<D>(x, i) += displacement;
  }, Work::Trivial);
}

template void integrate<2>(Particles<2>&, const Vec<2>&, float, int);
template void integrate<3>(Particles<3>&, const Vec<3>&, float, int);

}  // namespace verletpp
