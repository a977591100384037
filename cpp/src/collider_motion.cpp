// Kinematic colliders: each frame's motion, each substep's placement, and the bounds and
// sweep that let the contact list see a moving collider coming.
#include <Eigen/Geometry>
#include <cmath>

#include "validate.h"
#include "verletpp/world.h"

namespace verletpp {
namespace {

constexpr float kPi = 3.14159265358979f;

/// The rotation by rotation vector `spin` (2D: its z component).
template <int D> Mat<D> rotation_of(const Vec<3>& spin) {
  if constexpr (D == 2) {
    const float c = std::cos(spin[2]), s = std::sin(spin[2]);
    Mat<2> r;
    r << c, -s, s, c;
    return r;
  } else {
    const float angle = spin.norm();
    if (angle == 0.0f) return Mat<3>::Identity();
    return Eigen::AngleAxisf(angle, spin / angle).toRotationMatrix();
  }
}

/// The rotation vector of r (the inverse of rotation_of, angles in [-pi, pi]).
template <int D> Vec<3> spin_of(const Mat<D>& r) {
  if constexpr (D == 2) {
    return Vec<3>(0.0f, 0.0f, std::atan2(r(1, 0), r(0, 0)));
  } else {
    const Eigen::AngleAxisf turn(r);
    return turn.angle() * turn.axis();
  }
}

template <int D> float spin_angle(const Vec<3>& spin) { return D == 2 ? std::abs(spin[2]) : spin.norm(); }

template <int D> void require_point(const Vec<D>& v, const char* name) {
  for (int k = 0; k < D; ++k) require_coordinate(v[k], name);
}

template <int D> void require_pose(const Vec<D>& position, const Mat<D>& rotation) {
  require_point<D>(position, "position");
  require_rotation<D>(rotation, "rotation");
}

}  // namespace

template <int D> ColliderFrame<D> collider_frame(const ColliderMotion<D>& motion, float dt) {
  ColliderFrame<D> frame;
  frame.start_position = motion.position;
  frame.start_rotation = motion.rotation;
  if (motion.has_target) {
    frame.shift = motion.target_position - motion.position;
    frame.spin = spin_of<D>(Mat<D>(motion.target_rotation * motion.rotation.transpose()));
  } else {
    frame.shift = motion.velocity * dt;
    frame.spin = motion.angular_velocity * dt;
    if constexpr (D == 2) frame.spin.template head<2>().setZero();
  }
  frame.moving = !frame.shift.isZero(0.0f) || !frame.spin.isZero(0.0f);
  return frame;
}

template <int D> Placement<D> placement_at(const ColliderFrame<D>& frame, const Vec<D>& pivot, float t) {
  Placement<D> p;
  p.rotation = t == 0.0f ? frame.start_rotation : Mat<D>(rotation_of<D>(Vec<3>(frame.spin * t)) * frame.start_rotation);
  p.translation = frame.start_position + frame.shift * t - p.rotation * pivot;
  return p;
}

template <int D> void place_for_frame(Collider<D>& c, const ColliderFrame<D>& frame, const Vec<D>& pivot) {
  const Placement<D> start = placement_at<D>(frame, pivot, 0.0f), end = placement_at<D>(frame, pivot, 1.0f);
  const bool home = !frame.moving && start.rotation == Mat<D>::Identity() && start.translation.isZero(0.0f);
  c.placed = !home;
  c.placement = c.previous = start;
  const float angle = spin_angle<D>(frame.spin);
  const float inf = std::numeric_limits<float>::infinity();
  if (!c.shape_min.allFinite() || !c.shape_max.allFinite()) {
    // Unbounded (a half-plane): it stays unbounded; turning, every point of it may come near.
    if (home) c.bounds_min = c.shape_min, c.bounds_max = c.shape_max;
    else c.bounds_min.setConstant(-inf), c.bounds_max.setConstant(inf);
    c.sweep = frame.shift.norm() + (angle > 0.0f ? inf : 0.0f);
    return;
  }
  // The box of the shape's bounds' corners where the frame starts and ends, grown by how far
  // a turning corner bulges out past the chord between those two places.
  c.bounds_min.setConstant(inf), c.bounds_max.setConstant(-inf);
  float reach = 0.0f;  // the farthest corner from the pivot
  for (int corner = 0; corner < (1 << D); ++corner) {
    Vec<D> local;
    for (int k = 0; k < D; ++k) local[k] = (corner >> k) & 1 ? c.shape_max[k] : c.shape_min[k];
    reach = std::max(reach, (local - pivot).norm());
    for (const Placement<D>* at : {&start, &end}) {
      const Vec<D> world = at->to_world(local);
      c.bounds_min = c.bounds_min.cwiseMin(world), c.bounds_max = c.bounds_max.cwiseMax(world);
    }
  }
  const float bulge = reach * (1.0f - std::cos(0.5f * std::min(angle, kPi)));
  c.bounds_min.array() -= bulge, c.bounds_max.array() += bulge;
  c.sweep = frame.shift.norm() + angle * reach;
}

template <int D> ColliderMotion<D>& World<D>::collider_motion_at(std::int64_t index) {
  if (index < 0 || index >= static_cast<std::int64_t>(colliders_.size()))
    throw std::out_of_range("index: no collider " + std::to_string(index));
  return collider_motion_[static_cast<std::size_t>(index)];
}

template <int D>
void World<D>::set_collider_velocity(std::int64_t index, const Vec<D>& velocity, const Vec<3>& angular) {
  ColliderMotion<D>& m = collider_motion_at(index);
  for (int k = 0; k < D; ++k) require_speed(velocity[k], "velocity");
  for (int k = 0; k < 3; ++k) require_bounded(angular[k], 1e6f, "angular_velocity", "rad/s");
  m.velocity = velocity;
  m.angular_velocity = angular;
  if constexpr (D == 2) m.angular_velocity.template head<2>().setZero();
  wake_all();
}

template <int D> void World<D>::move_collider(std::int64_t index, const Vec<D>& position, const Mat<D>& rotation) {
  ColliderMotion<D>& m = collider_motion_at(index);
  require_pose<D>(position, rotation);
  m.has_target = true;
  m.target_position = position;
  m.target_rotation = rotation;
  wake_all();
}

template <int D> void World<D>::set_collider_pivot(std::int64_t index, const Vec<D>& pivot) {
  ColliderMotion<D>& m = collider_motion_at(index);
  require_point<D>(pivot, "pivot");
  // The collider stays where it is: the pivot's world position follows it.
  m.position = m.placement().to_world(pivot);
  m.pivot = pivot;
  place_colliders();
}

template <int D> void World<D>::set_collider_pose(std::int64_t index, const Vec<D>& position, const Mat<D>& rotation) {
  ColliderMotion<D>& m = collider_motion_at(index);
  require_pose<D>(position, rotation);
  m.position = position;
  m.rotation = rotation;
  m.has_target = false;
  place_colliders();
  wake_all();
}

template <int D> bool World<D>::begin_collider_frame(float dt) {
  bool any = false;
  collider_frames_.resize(colliders_.size());
  for (std::size_t i = 0; i < colliders_.size(); ++i) {
    if (!collider_motion_[i].moving()) {
      collider_frames_[i].moving = false;
      continue;
    }
    collider_frames_[i] = collider_frame<D>(collider_motion_[i], dt);
    place_for_frame<D>(colliders_[i], collider_frames_[i], collider_motion_[i].pivot);
    any = any || collider_frames_[i].moving;
  }
  if (any) collider_grid_.stale = true;  // swept bounds
  return any;
}

template <int D> void World<D>::place_colliders_for_substep(int substep, int substeps) {
  const float from = static_cast<float>(substep) / static_cast<float>(substeps);
  const float to = static_cast<float>(substep + 1) / static_cast<float>(substeps);
  for (std::size_t i = 0; i < colliders_.size(); ++i) {
    if (!collider_frames_[i].moving) continue;
    const Vec<D>& pivot = collider_motion_[i].pivot;
    colliders_[i].previous = placement_at<D>(collider_frames_[i], pivot, from);
    colliders_[i].placement = placement_at<D>(collider_frames_[i], pivot, to);
  }
}

template <int D> void World<D>::end_collider_frame() {
  bool moved = false;
  for (std::size_t i = 0; i < colliders_.size(); ++i) {
    ColliderMotion<D>& m = collider_motion_[i];
    if (collider_frames_[i].moving) {
      const Placement<D> end = placement_at<D>(collider_frames_[i], m.pivot, 1.0f);
      m.rotation = end.rotation;
      m.position = collider_frames_[i].start_position + collider_frames_[i].shift;
      moved = true;
    }
    m.has_target = false;
    collider_frames_[i].moving = false;
  }
  if (moved) place_colliders();
}

template <int D> void World<D>::place_colliders() {
  collider_grid_.stale = true;
  collider_frames_.resize(colliders_.size());
  for (std::size_t i = 0; i < colliders_.size(); ++i) {
    ColliderFrame<D> still;
    still.start_position = collider_motion_[i].position;
    still.start_rotation = collider_motion_[i].rotation;
    place_for_frame<D>(colliders_[i], still, collider_motion_[i].pivot);
    collider_frames_[i].moving = false;
  }
}

#define VERLETPP_INSTANTIATE(D)                                                                            \
  template ColliderFrame<D> collider_frame<D>(const ColliderMotion<D>&, float);                            \
  template Placement<D> placement_at<D>(const ColliderFrame<D>&, const Vec<D>&, float);                    \
  template void place_for_frame<D>(Collider<D>&, const ColliderFrame<D>&, const Vec<D>&);                  \
  template ColliderMotion<D>& World<D>::collider_motion_at(std::int64_t);                                  \
  template void World<D>::set_collider_velocity(std::int64_t, const Vec<D>&, const Vec<3>&);               \
  template void World<D>::move_collider(std::int64_t, const Vec<D>&, const Mat<D>&);                       \
  template void World<D>::set_collider_pivot(std::int64_t, const Vec<D>&);                                 \
  template void World<D>::set_collider_pose(std::int64_t, const Vec<D>&, const Mat<D>&);                   \
  template bool World<D>::begin_collider_frame(float);                                                     \
  template void World<D>::place_colliders_for_substep(int, int);                                           \
  template void World<D>::end_collider_frame();                                                            \
  template void World<D>::place_colliders();
VERLETPP_INSTANTIATE(2)
VERLETPP_INSTANTIATE(3)
#undef VERLETPP_INSTANTIATE

}  // namespace verletpp
