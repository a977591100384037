// Stage 3: every constraint type, `iterations` Gauss-Seidel passes per substep. Distance
// constraints and pins live here; the other types have their own files.
#include <cmath>

#include "colouring.h"
#include "constraint_passes.h"
#include "stages.h"

namespace verletpp {
namespace {

// One XPBD projection. With C = |x_a - x_b| - L and alpha~ = compliance / h^2,
//   dlambda = (-C - alpha~ lambda) / (w_a + w_b + alpha~),
//   x_a += w_a dlambda n, x_b -= w_b dlambda n.
// Positions and displacements move together (x_prev is untouched, as in Verlet).
template <int D>
inline void project(Particles<D>& p, DistanceConstraints::Packed& c, float inverse_h2) {
  const std::size_t a = static_cast<std::size_t>(c.a), b = static_cast<std::size_t>(c.b);
  const float wa = p.inverse_mass[a], wb = p.inverse_mass[b];
  const float alpha = c.compliance * inverse_h2;
  const float denominator = wa + wb + alpha;
  if (denominator <= 0.0f) return;  // two kinematic ends, rigid
  const Vec<D> delta = row<D>(p.position.data(), a) - row<D>(p.position.data(), b);
  const float length = delta.norm();
  // Coincident ends have no direction: use the fixed one rather than dividing by zero.
  const Vec<D> n = length > 0.0f ? Vec<D>(delta / length) : fallback_normal<D>();
  const float violation = length - c.rest_length;
  if (c.tether && violation <= 0.0f) return;  // a slack rope pulls nothing
  const float dlambda = (-violation - alpha * c.lambda) / denominator;
  c.lambda += dlambda;
  const Vec<D> step = dlambda * n;
  move_particle<D>(p, a, wa * step);
  move_particle<D>(p, b, -wb * step);
}

// Colours the rows and lays them out packed in solve order.
void prepare(DistanceConstraints& c, std::size_t particle_count) {
  colour_rows(c.solve_order, c.size(), 2, particle_count,
              [&](std::size_t k, int j) { return static_cast<std::size_t>(j == 0 ? c.a[k] : c.b[k]); });
  c.packed.resize(c.size());
  for (std::size_t s = 0; s < c.size(); ++s) {
    const std::size_t k = static_cast<std::size_t>(c.solve_order.order[s]);
    c.packed[s] = {c.a[k], c.b[k], c.rest_length[k], c.compliance[k], c.tether[k], 0.0f};
  }
}

}  // namespace

// A pin is a distance-0 constraint to a fixed point: C = |x - target|.
template <int D> inline void project_pin(Particles<D>& p, Pins<D>& pins, std::size_t k, float alpha) {
  const std::size_t i = pins.particle[k];
  const float w = p.inverse_mass[i];
  if (w + alpha <= 0.0f) return;
  const Vec<D> delta = row<D>(p.position.data(), i) - row<D>(pins.target.data(), k);
  const float length = delta.norm();
  if (length <= 0.0f) return;
  const float dlambda = (-length - alpha * pins.lambda[k]) / (w + alpha);
  pins.lambda[k] += dlambda;
  move_particle<D>(p, i, (w * dlambda / length) * delta);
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

// Pass order: distances (the structure), angles, volumes, shape groups (whole bodies), and
// pins last, so that a dragged or anchored particle ends each pass where it is held.
//
// Shape-group members also meet the colliders in every pass. With the colliders only in
// stage 4, after the fit, a body landing on the floor stayed compressed: each substep the
// fit pulled its lowest spheres back into the floor and stage 4 pushed them out, so the
// squeeze grew and sprang back as a bounce (a box of spheres dropped 4.4 m at restitution 0
// rebounded 0.56 m, 13%; now under 1%). Solving both in the same Gauss-Seidel passes leaves
// the body rigid and out of the floor together.
template <int D>
void solve_constraints(Particles<D>& particles, Constraints<D>& constraints, const std::vector<Collider<D>>& colliders,
                       const ContactContext& context, float h, int iterations, int threads) {
  if (constraints.size() == 0) return;
  DistanceConstraints& distance = constraints.distance;
  Pins<D>& pins = constraints.pins;
  if (distance.solve_order.dirty) prepare(distance, particles.size());
  for (DistanceConstraints::Packed& c : distance.packed) c.lambda = 0.0f;
  for (auto* lambda : {&constraints.angles.lambda, &constraints.volumes.lambda, &pins.lambda})
    std::fill(lambda->begin(), lambda->end(), 0.0f);
  const float inverse_h2 = 1.0f / (h * h);
  for (int pass = 0; pass < iterations; ++pass) {
    for_each_coloured(distance.solve_order, threads,
                      [&](std::int64_t s) { project<D>(particles, distance.packed[s], inverse_h2); });
    if (constraints.angles.size()) solve_angles_pass<D>(particles, constraints.angles, inverse_h2, threads);
    if (constraints.volumes.size()) solve_volumes_pass<D>(particles, constraints.volumes, inverse_h2);
    if (constraints.shapes.size()) {
      solve_shape_groups_pass<D>(particles, constraints.shapes, iterations);
      if (!colliders.empty()) collide_rows_with_colliders<D>(particles, constraints.shapes.members, colliders, context);
    }
    for (std::size_t k = 0; k < pins.size(); ++k) project_pin<D>(particles, pins, k, pins.compliance[k] * inverse_h2);
  }
  damp<D>(particles, distance, h);
  // The force a link transmits is its multiplier over h^2 (lambda < 0 pulls the ends
  // together). One substep's value rings after a load changes, because a few Gauss-Seidel
  // passes have not carried it along the structure yet (a chain released at rest shows about
  // +50% on its top link, at 8 and at 16 substeps); averaged over the last ~frame (time constant
  // kTensionTimeConstant) it is the load, and breaks happen at the same load for any substep count.
  const float blend = 1.0f - std::exp(-h / kTensionTimeConstant);
  for (std::size_t s = 0; s < distance.packed.size(); ++s) {
    float& tension = distance.tension[static_cast<std::size_t>(distance.solve_order.order[s])];
    tension += blend * (-distance.packed[s].lambda * inverse_h2 - tension);
  }
}

template <int D>
std::vector<std::pair<std::int64_t, float>> constraints_to_break(const Particles<D>& particles,
                                                                 const DistanceConstraints& constraints) {
  std::vector<std::pair<std::int64_t, float>> broken;
  for (std::size_t k = 0; k < constraints.size(); ++k) {
    const float strain_limit = constraints.break_strain[k], force_limit = constraints.break_force[k];
    if (strain_limit <= 0.0f && force_limit <= 0.0f) continue;
    const float length = (row<D>(particles.position.data(), constraints.a[k]) -
                          row<D>(particles.position.data(), constraints.b[k])).norm();
    const float rest = constraints.rest_length[k];
    const float strain = rest > 0.0f ? std::abs(length - rest) / rest : 0.0f;
    const bool overstrained = strain_limit > 0.0f && rest > 0.0f && strain > strain_limit;
    const bool overloaded = force_limit > 0.0f && constraints.tension[k] > force_limit;
    if (overstrained || overloaded) broken.emplace_back(static_cast<std::int64_t>(k), strain);
  }
  return broken;
}

template void solve_constraints<2>(Particles<2>&, Constraints<2>&, const std::vector<Collider<2>>&,
                                   const ContactContext&, float, int, int);
template void solve_constraints<3>(Particles<3>&, Constraints<3>&, const std::vector<Collider<3>>&,
                                   const ContactContext&, float, int, int);
template std::vector<std::pair<std::int64_t, float>> constraints_to_break<2>(const Particles<2>&,
                                                                            const DistanceConstraints&);
template std::vector<std::pair<std::int64_t, float>> constraints_to_break<3>(const Particles<3>&,
                                                                            const DistanceConstraints&);

}  // namespace verletpp
