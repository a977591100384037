#pragma once
/// Kinematic colliders: how a collider moves from frame to frame (platforms, paddles, drums).
#include "verletpp/colliders.h"

namespace verletpp {

/// A collider's pose and how it changes. The pose places the shape's `pivot` (a point of the
/// shape's own frame, by default the centre of its bounds) at `position` and turns the shape
/// by `rotation` about it. Each frame the world moves it to `target_*` when one is set (then
/// forgets the target), else along `velocity` and `angular_velocity` (about the pivot), and
/// within the frame it moves smoothly: the pivot along a straight line, the rotation at a
/// steady rate. Contacts feel the surface's own motion, so friction carries what rests on it.
template <int D> struct ColliderMotion {
  Vec<D> pivot = Vec<D>::Zero();
  Vec<D> position = Vec<D>::Zero();
  Mat<D> rotation = Mat<D>::Identity();
  Vec<D> velocity = Vec<D>::Zero();                 // m/s, of the pivot
  Vec<3> angular_velocity = Vec<3>::Zero();         // rad/s; 2D turns by the z component only
  bool has_target = false;
  Vec<D> target_position = Vec<D>::Zero();
  Mat<D> target_rotation = Mat<D>::Identity();

  Placement<D> placement() const { return {rotation, position - rotation * pivot}; }
  /// Still, and where it was added: the shape needs no placement at all.
  bool at_home() const { return !moving() && position == pivot && rotation == Mat<D>::Identity(); }
  bool moving() const { return has_target || !velocity.isZero(0.0f) || !angular_velocity.isZero(0.0f); }
};

/// One frame of a collider's motion: from the pose it starts at, `spin` (a rotation vector,
/// its angle over the whole frame; 2D: the z component) and `shift` (the pivot's).
template <int D> struct ColliderFrame {
  Vec<D> start_position = Vec<D>::Zero();
  Mat<D> start_rotation = Mat<D>::Identity();
  Vec<D> shift = Vec<D>::Zero();
  Vec<3> spin = Vec<3>::Zero();
  bool moving = false;
};

/// The frame of motion of `motion` over dt (its target, or its velocities).
template <int D> ColliderFrame<D> collider_frame(const ColliderMotion<D>& motion, float dt);

/// The placement a fraction t in [0, 1] through the frame.
template <int D> Placement<D> placement_at(const ColliderFrame<D>& frame, const Vec<D>& pivot, float t);

/// Sets c's world bounds and sweep for a frame of motion (or for a still pose, frame.moving
/// false), from its shape's bounds.
template <int D> void place_for_frame(Collider<D>& c, const ColliderFrame<D>& frame, const Vec<D>& pivot);

}  // namespace verletpp
