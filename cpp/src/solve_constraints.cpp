// Stage 3: XPBD distance constraints, Gauss-Seidel in colour order.
#include <cmath>

#include "parallel.h"
#include "stages.h"

namespace verletpp {
namespace {

// Greedy colouring in row order: a constraint takes the lowest colour that neither of
// its particles has used yet. Chains need 2 colours, cloth about 8. Rows past 63
// colours all go to one last colour that is solved serially.
constexpr int kMaxColours = 64;

template <int D> void colour(DistanceConstraints& c, std::size_t particle_count) {
  std::vector<std::uint64_t> used(particle_count, 0);
  std::vector<std::int32_t> colour_of(c.size());
  std::vector<std::int32_t> per_colour(kMaxColours, 0);
  for (std::size_t k = 0; k < c.size(); ++k) {
    const std::uint64_t taken = used[c.a[k]] | used[c.b[k]];
    int chosen = kMaxColours - 1;
    for (int col = 0; col < kMaxColours - 1; ++col)
      if (!(taken & (std::uint64_t{1} << col))) {
        chosen = col;
        break;
      }
    colour_of[k] = chosen;
    ++per_colour[chosen];
    if (chosen < kMaxColours - 1) {
      used[c.a[k]] |= std::uint64_t{1} << chosen;
      used[c.b[k]] |= std::uint64_t{1} << chosen;
    }
  }
  c.colour_begin.assign(kMaxColours + 1, 0);
  for (int col = 0; col < kMaxColours; ++col) c.colour_begin[col + 1] = c.colour_begin[col] + per_colour[col];
  std::vector<std::int32_t> next(c.colour_begin.begin(), c.colour_begin.end() - 1);
  c.order.resize(c.size());
  for (std::size_t k = 0; k < c.size(); ++k) c.order[next[colour_of[k]]++] = static_cast<std::int32_t>(k);
  c.order_dirty = false;
}

// One XPBD projection. With C = |x_a - x_b| - L and alpha~ = compliance / h^2,
//   dlambda = (-C - alpha~ lambda) / (w_a + w_b + alpha~),
//   x_a += w_a dlambda n, x_b -= w_b dlambda n.
// Positions and displacements move together (x_prev is untouched, as in Verlet).
template <int D>
inline void project(Particles<D>& p, DistanceConstraints& c, std::int32_t k, float alpha) {
  const std::size_t a = c.a[k], b = c.b[k];
  const float wa = p.inverse_mass[a], wb = p.inverse_mass[b];
  const float denominator = wa + wb + alpha;
  if (denominator <= 0.0f) return;  // two kinematic ends, rigid
  auto xa = row<D>(p.position.data(), a);
  auto xb = row<D>(p.position.data(), b);
  const Vec<D> delta = xa - xb;
  const float length = delta.norm();
  // Coincident ends have no direction: use the fixed one rather than dividing by zero.
  const Vec<D> n = length > 0.0f ? Vec<D>(delta / length) : fallback_normal<D>();
  const float violation = length - c.rest_length[k];
  if (c.tether[k] && violation <= 0.0f) return;  // a slack rope pulls nothing
  const float dlambda = (-violation - alpha * c.lambda[k]) / denominator;
  c.lambda[k] += dlambda;
  const Vec<D> step = dlambda * n;
  xa += wa * step;
  row<D>(p.displacement.data(), a) += wa * step;
  xb -= wb * step;
  row<D>(p.displacement.data(), b) -= wb * step;
}

}  // namespace

// A pin is a distance-0 constraint to a fixed point: C = |x - target|.
template <int D> inline void project_pin(Particles<D>& p, Pins<D>& pins, std::size_t k, float alpha) {
  const std::size_t i = pins.particle[k];
  const float w = p.inverse_mass[i];
  if (w + alpha <= 0.0f) return;
  auto x = row<D>(p.position.data(), i);
  const Vec<D> delta = x - row<D>(pins.target.data(), k);
  const float length = delta.norm();
  if (length <= 0.0f) return;
  const float dlambda = (-length - alpha * pins.lambda[k]) / (w + alpha);
  pins.lambda[k] += dlambda;
  const Vec<D> step = (w * dlambda / length) * delta;
  x += step;
  row<D>(p.displacement.data(), i) += step;
}

// Damping removes a fraction min(1, damping h) of the relative speed along each damped
// constraint once per substep, in row order (serial: damped constraints are few).
template <int D> void damp(Particles<D>& p, const DistanceConstraints& c, float h) {
  for (std::size_t k = 0; k < c.size(); ++k) {
    if (c.damping[k] <= 0.0f) continue;
    const std::size_t a = c.a[k], b = c.b[k];
    const float wa = p.inverse_mass[a], wb = p.inverse_mass[b];
    if (wa + wb <= 0.0f) continue;
    const Vec<D> delta = row<D>(p.position.data(), a) - row<D>(p.position.data(), b);
    const float length = delta.norm();
    if (length <= 0.0f) continue;
    const Vec<D> n = delta / length;
    auto da = row<D>(p.displacement.data(), a);
    auto db = row<D>(p.displacement.data(), b);
    const float along = (da - db).dot(n) * std::min(1.0f, c.damping[k] * h) / (wa + wb);
    da -= (wa * along) * n;
    db += (wb * along) * n;
  }
}

template <int D>
void solve_distance_constraints(Particles<D>& particles, DistanceConstraints& constraints, Pins<D>& pins, float h,
                                int iterations, int threads) {
  if (constraints.size() == 0 && pins.size() == 0) return;
  if (constraints.order_dirty) colour<D>(constraints, particles.size());
  std::fill(constraints.lambda.begin(), constraints.lambda.end(), 0.0f);
  std::fill(pins.lambda.begin(), pins.lambda.end(), 0.0f);
  const float inverse_h2 = 1.0f / (h * h);
  auto solve = [&](std::int64_t s) {
    const std::int32_t k = constraints.order[s];
    project<D>(particles, constraints, k, constraints.compliance[k] * inverse_h2);
  };
  for (int pass = 0; pass < iterations; ++pass) {
    for (int col = 0; col < kMaxColours; ++col) {
      const std::int64_t begin = constraints.colour_begin[col], end = constraints.colour_begin[col + 1];
      // The overflow colour may share particles between rows: it always runs serially.
      const int nt = col == kMaxColours - 1 ? 1 : threads_for(end - begin, threads);
      if (nt == 1) {
        for (std::int64_t s = begin; s < end; ++s) solve(s);
        continue;
      }
#pragma omp parallel for schedule(static) num_threads(nt)
      for (std::int64_t s = begin; s < end; ++s) solve(s);
    }
    for (std::size_t k = 0; k < pins.size(); ++k) project_pin<D>(particles, pins, k, pins.compliance[k] * inverse_h2);
  }
  damp<D>(particles, constraints, h);
}

template <int D>
std::vector<std::pair<std::int64_t, float>> strained_past_breaking(const Particles<D>& particles,
                                                                   const DistanceConstraints& constraints) {
  std::vector<std::pair<std::int64_t, float>> broken;
  for (std::size_t k = 0; k < constraints.size(); ++k) {
    const float limit = constraints.break_strain[k];
    if (limit <= 0.0f) continue;
    const float length = (row<D>(particles.position.data(), constraints.a[k]) -
                          row<D>(particles.position.data(), constraints.b[k])).norm();
    const float rest = constraints.rest_length[k];
    if (rest <= 0.0f) continue;
    const float strain = std::abs(length - rest) / rest;
    if (strain > limit) broken.emplace_back(static_cast<std::int64_t>(k), strain);
  }
  return broken;
}

template void solve_distance_constraints<2>(Particles<2>&, DistanceConstraints&, Pins<2>&, float, int, int);
template void solve_distance_constraints<3>(Particles<3>&, DistanceConstraints&, Pins<3>&, float, int, int);
template std::vector<std::pair<std::int64_t, float>> strained_past_breaking<2>(const Particles<2>&,
                                                                              const DistanceConstraints&);
template std::vector<std::pair<std::int64_t, float>> strained_past_breaking<3>(const Particles<3>&,
                                                                              const DistanceConstraints&);

}  // namespace verletpp
