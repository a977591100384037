#pragma once
// One solver pass of each constraint type; stage 3 (solve_constraints.cpp) runs them in turn.
#include <Eigen/Geometry>

#include "verletpp/math.h"
#include "verletpp/constraints.h"
#include "verletpp/particles.h"

namespace verletpp {

/// Moves particle `row` by `step`: position and displacement together, so x_prev stays
/// where it was (exactly what Verlet does when a constraint moves a particle).
template <int D> inline void move_particle(Particles<D>& p, std::size_t row, const Vec<D>& step) {
  verletpp::row<D>(p.position.data(), row) += step;
  verletpp::row<D>(p.displacement.data(), row) += step;
}

/// One XPBD pass over the angle constraints in colour order.
template <int D> void solve_angles_pass(Particles<D>& p, AngleConstraints& c, float inverse_h2, int threads);

/// One of `iterations` passes over the shape groups: together they move each group its
/// stiffness of the way to its goal shape.
template <int D> void solve_shape_groups_pass(Particles<D>& p, ShapeGroups<D>& groups, int iterations);

/// One XPBD pass over the area / volume constraints (serial: they are few and large).
template <int D> void solve_volumes_pass(Particles<D>& p, VolumeConstraints& c, float inverse_h2);

/// Enclosed area (2D) or volume (3D) of volume constraint k at the current positions.
template <int D> float enclosed_volume(const Particles<D>& p, const VolumeConstraints& c, std::size_t k);

/// Best-fit rigid motion of shape group g: refreshes its center and rotation.
template <int D> void fit_shape_group(const Particles<D>& p, ShapeGroups<D>& groups, std::size_t g);

}  // namespace verletpp
