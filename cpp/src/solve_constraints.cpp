// Stage 3: every constraint type, `iterations` Gauss-Seidel passes per substep. Each type's
// pass lives in its own file; this one says in what order they run.
#include <algorithm>

#include "constraint_passes.h"
#include "stages.h"

namespace verletpp {

// Pass order: distances (the structure), long-range attachments (right after the links, so
// that no pass ends with a rope longer than its attachments allow), angles, volumes, shape
// groups (whole bodies), and pins last, so that a dragged or anchored particle ends each
// pass where it is held.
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
  begin_distance_solve(constraints.distance, particles.size());
  for (auto* lambda : {&constraints.angles.lambda, &constraints.volumes.lambda, &constraints.pins.lambda})
    std::fill(lambda->begin(), lambda->end(), 0.0f);
  const float inverse_h2 = 1.0f / (h * h);
  for (int pass = 0; pass < iterations; ++pass) {
    solve_distance_pass<D>(particles, constraints.distance, inverse_h2, threads);
    if (constraints.long_range.size()) solve_long_range_pass<D>(particles, constraints.long_range);
    if (constraints.angles.size()) solve_angles_pass<D>(particles, constraints.angles, inverse_h2, threads);
    if (constraints.volumes.size()) solve_volumes_pass<D>(particles, constraints.volumes, inverse_h2);
    if (constraints.shapes.size()) {
      solve_shape_groups_pass<D>(particles, constraints.shapes, iterations);
      if (!colliders.empty()) collide_rows_with_colliders<D>(particles, constraints.shapes.members, colliders, context);
    }
    solve_pins_pass<D>(particles, constraints.pins, inverse_h2);
  }
  end_distance_solve<D>(particles, constraints.distance, h);
}

template void solve_constraints<2>(Particles<2>&, Constraints<2>&, const std::vector<Collider<2>>&,
                                   const ContactContext&, float, int, int);
template void solve_constraints<3>(Particles<3>&, Constraints<3>&, const std::vector<Collider<3>>&,
                                   const ContactContext&, float, int, int);

}  // namespace verletpp
