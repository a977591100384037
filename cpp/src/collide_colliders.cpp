// Stage 4: static collisions against signed distance fields.
#include "contact.h"
#include "parallel.h"
#include "stages.h"

namespace verletpp {

namespace {

// Pushes particle row i out of every collider it touches; returns how many. Colliders are
// visited in the order they were added; a particle in a corner is pushed out of each in turn.
template <int D>
std::int64_t collide_particle(Particles<D>& particles, std::size_t i, const std::vector<Collider<D>>& colliders,
                              const ContactContext& context) {
  std::int64_t contacts = 0;
  if (particles.inverse_mass[i] <= 0.0f) return contacts;
  const float r = particles.radius[i];
  auto xi = row<D>(particles.position.data(), i);
  auto di = row<D>(particles.displacement.data(), i);
  for (const Collider<D>& c : colliders) {
    if (!may_touch<D>(c, xi, r)) continue;
    const Vec<D> p = xi;
    const float distance = verletpp::distance<D>(c, p);
    if (distance >= r) continue;
    const Vec<D> n = gradient<D>(c, p);
    // The collider is static: the relative displacement is the particle's own.
    const ContactResponse<D> response = contact_response<D>(Vec<D>(di), n, r - distance,
                                                            context.pair(particles.material[i], c.material),
                                                            context.restitution_threshold, context.push_limit);
    xi += response.correction;
    di += response.correction;
    if (response.has_velocity_change) di += response.velocity_change;
    ++contacts;
  }
  return contacts;
}

}  // namespace

// Each particle is handled on its own (colliders are static), so the loop is
// element-wise and thread-count independent.
template <int D>
std::int64_t collide_colliders(Particles<D>& particles, const std::vector<Collider<D>>& colliders,
                               const ContactContext& context, int threads) {
  if (colliders.empty()) return 0;
  const std::int64_t n = static_cast<std::int64_t>(particles.size());
  return parallel_count(n, threads, [&](std::int64_t i) {
    return collide_particle<D>(particles, static_cast<std::size_t>(i), colliders, context);
  });
}

template <int D>
void collide_rows_with_colliders(Particles<D>& particles, const std::vector<std::int32_t>& rows,
                                 const std::vector<Collider<D>>& colliders, const ContactContext& context) {
  for (const std::int32_t i : rows) collide_particle<D>(particles, static_cast<std::size_t>(i), colliders, context);
}

template std::int64_t collide_colliders<2>(Particles<2>&, const std::vector<Collider<2>>&, const ContactContext&, int);
template std::int64_t collide_colliders<3>(Particles<3>&, const std::vector<Collider<3>>&, const ContactContext&, int);
template void collide_rows_with_colliders<2>(Particles<2>&, const std::vector<std::int32_t>&,
                                             const std::vector<Collider<2>>&, const ContactContext&);
template void collide_rows_with_colliders<3>(Particles<3>&, const std::vector<std::int32_t>&,
                                             const std::vector<Collider<3>>&, const ContactContext&);

}  // namespace verletpp
