// Continuous collision between particles (stage 1b, after integration).
//
// Why: the contact list reaches a particle's neighbours within its skin, which is capped
// near the largest radius; a particle that moves further than its own radius in a substep
// can pass a whole sphere between two substeps and never touch it. Each such fast particle
// is swept from where it was along its displacement against the particles near that path
// (a ray walk through a grid of the particles as they are now, each sphere grown by the
// fast one's radius) and put back where it first touches one; the two then share their
// approach along the contact normal (a perfectly inelastic impact, which conserves
// momentum), and the contact solve takes it from there as for any landing. Only fast
// particles pay: without one, the stage is a scan of the displacements.
//
// Determinism: fast particles are swept one after the other in row order, whatever the
// thread count (they are few, and a hit changes two particles).
#include <cmath>
#include <vector>

#include "particle_index.h"
#include "stages.h"

namespace verletpp {

template <int D>
std::int64_t sweep_fast_particles(Particles<D>& p, std::int64_t fast_count, const ContactContext& context,
                                  float max_radius, bool all, int threads) {
  if (fast_count == 0) return 0;
  const std::size_t n = p.size();
  std::vector<std::uint32_t> fast;
  for (std::size_t i = 0; i < n; ++i) {
    if (!(all || p.bullet[i]) || p.inverse_mass[i] <= 0.0f) continue;  // kinematic or asleep: moves as told
    const float r = p.radius[i];
    if (row<D>(p.displacement.data(), i).squaredNorm() > r * r) fast.push_back(static_cast<std::uint32_t>(i));
  }
  if (fast.empty()) return 0;
  const ParticleIndex<D> index(p, max_radius, QueryFilter{}, threads);
  std::int64_t hits = 0;
  for (const std::uint32_t i : fast) {
    auto x = row<D>(p.position.data(), i);
    auto d = row<D>(p.displacement.data(), i);
    const float r = p.radius[i];
    const float length = d.norm();
    if (!(length > r)) continue;  // an earlier hit slowed it
    const Vec<D> start = Vec<D>(x) - d, direction = d / length;
    const float touch = 1e-3f * r;  // closer than this counts as touching
    float first = length;
    std::int64_t other = -1;
    index.walk_ray(start, direction, length, r, [&](std::uint32_t j, float t) {
      if (j == i || !may_collide(p, i, j, context)) return first;
      const Vec<D> from = start - row<D>(p.position.data(), j);
      if (from.norm() - r - p.radius[j] <= touch) {
        // Touching where it started: the contact holds it if it moves in, lets it go if out.
        if (from.dot(direction) >= 0.0f) return first;
        t = 0.0f;
      }
      if (t < first || (t == first && other >= 0 && j < other)) first = t, other = j;
      return first;
    });
    if (other < 0) continue;
    x = start + first * direction;
    const std::size_t j = static_cast<std::size_t>(other);
    auto dj = row<D>(p.displacement.data(), j);
    const Vec<D> normal = direction_or_fallback<D>(Vec<D>(x - row<D>(p.position.data(), j)));
    const float approach = (d - dj).dot(normal);
    const float wi = p.inverse_mass[i], wj = p.inverse_mass[j];
    if (approach < 0.0f) {
      const float impulse = approach / (wi + wj);
      d -= wi * impulse * normal;
      dj += wj * impulse * normal;
    }
    ++hits;
  }
  return hits;
}

template std::int64_t sweep_fast_particles<2>(Particles<2>&, std::int64_t, const ContactContext&, float, bool, int);
template std::int64_t sweep_fast_particles<3>(Particles<3>&, std::int64_t, const ContactContext&, float, bool, int);

}  // namespace verletpp
