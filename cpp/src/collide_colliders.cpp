// Shape-group members against the colliders, inside the constraint passes (stage 3): a
// rigid body's members must meet the floor while shape matching moves them, or the body
// springs back from the squeeze its landing left. Every other particle meets the colliders
// in the contact solve (solve_contacts.cpp).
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
    // Relative to the collider's surface (zero motion for a still one).
    const ContactResponse<D> response = contact_response<D>(Vec<D>(di - surface_motion<D>(c, p)), n, r - distance,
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

template <int D>
void collide_rows_with_colliders(Particles<D>& particles, const std::vector<std::int32_t>& rows,
                                 const std::vector<Collider<D>>& colliders, const ContactContext& context) {
  for (const std::int32_t i : rows) collide_particle<D>(particles, static_cast<std::size_t>(i), colliders, context);
}

template void collide_rows_with_colliders<2>(Particles<2>&, const std::vector<std::int32_t>&,
                                             const std::vector<Collider<2>>&, const ContactContext&);
template void collide_rows_with_colliders<3>(Particles<3>&, const std::vector<std::int32_t>&,
                                             const std::vector<Collider<3>>&, const ContactContext&);

}  // namespace verletpp
