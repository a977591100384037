#pragma once
// One solver pass of each constraint type (each defined in its type's file); stage 3
// (solve_constraints.cpp) runs them in turn.
#include <Eigen/Geometry>
#include <cmath>

#include "verletpp/math.h"
#include "verletpp/constraints.h"
#include "verletpp/particles.h"

namespace verletpp {

constexpr float kPi = 3.14159265358979323846f;

/// The angle AngleConstraints keeps, between arms u = a - b and v = c - b: 2D signed
/// (counter-clockwise from u to v) in (-pi, pi], straight being +pi; 3D unsigned in [0, pi].
template <int D> inline float angle_between(const Vec<D>& u, const Vec<D>& v) {
  if constexpr (D == 2) {
    const float angle = std::atan2(u.x() * v.y() - u.y() * v.x(), u.dot(v));
    return angle <= -kPi ? kPi : angle;
  } else {
    return std::atan2(u.cross(v).norm(), u.dot(v));
  }
}

/// Moves particle `row` by `step`: position and displacement together, so x_prev stays
/// where it was (exactly what Verlet does when a constraint moves a particle).
template <int D> inline void move_particle(Particles<D>& p, std::size_t row, const Vec<D>& step) {
  verletpp::row<D>(p.position.data(), row) += step;
  verletpp::row<D>(p.displacement.data(), row) += step;
}

/// Distance constraints (distance_constraints.cpp): the stage's start colours and packs the
/// rows when they changed and zeroes the multipliers; each pass projects them in colour
/// order; the end damps them and updates their tension.
void begin_distance_solve(DistanceConstraints& c, std::size_t particle_count);
template <int D> void solve_distance_pass(Particles<D>& p, DistanceConstraints& c, float inverse_h2, int threads);
template <int D> void end_distance_solve(Particles<D>& p, DistanceConstraints& c, float h);

/// One pass over the long-range attachments, in row order (long_range_attachments.cpp).
template <int D> void solve_long_range_pass(Particles<D>& p, const LongRangeAttachments& attachments);

/// One XPBD pass over the pins, in row order (pins.cpp).
template <int D> void solve_pins_pass(Particles<D>& p, Pins<D>& pins, float inverse_h2);

/// One XPBD pass over the angle constraints in colour order.
template <int D> void solve_angles_pass(Particles<D>& p, AngleConstraints& c, float inverse_h2, int threads);

/// One of `iterations` passes over the shape groups: together they move each group its
/// stiffness of the way to its goal shape.
template <int D> void solve_shape_groups_pass(Particles<D>& p, ShapeGroups<D>& groups, int iterations);

/// One XPBD pass over the area / volume constraints (serial: they are few and large).
template <int D> void solve_volumes_pass(Particles<D>& p, VolumeConstraints& c, float inverse_h2);

/// Enclosed area (2D) or volume (3D) of volume constraint k at the current positions.
template <int D> float enclosed_volume(const Particles<D>& p, const VolumeConstraints& c, std::size_t k);

/// Shifts group g's rest offsets so that their mass-weighted mean (dynamic members) is zero.
template <int D> void recentre_rest_offsets(const Particles<D>& p, ShapeGroups<D>& groups, std::size_t g);

/// Best-fit rigid motion of shape group g: refreshes its center and rotation, and returns
/// the centre of mass relative to the group's first member.
template <int D> Vec<D> fit_shape_group(const Particles<D>& p, ShapeGroups<D>& groups, std::size_t g);

}  // namespace verletpp
