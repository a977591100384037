#pragma once
/// Static colliders described by signed distance fields (negative inside).
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <memory>

#include "verletpp/math.h"
#include "verletpp/sampled_field.h"

namespace verletpp {

enum class ShapeType : std::uint8_t {
  Box, OrientedBox, Sphere, Capsule, HalfPlane, Sampled,
  Union, Intersection, Subtraction, SmoothUnion,  // of two operand colliders
};
constexpr ShapeType kLastShapeType = ShapeType::SmoothUnion;

template <int D> struct Composite;

/// Where a collider's shape is: world = rotation * local + translation.
template <int D> struct Placement {
  Mat<D> rotation = Mat<D>::Identity();
  Vec<D> translation = Vec<D>::Zero();
  Vec<D> to_world(const Vec<D>& local) const { return rotation * local + translation; }
  Vec<D> to_local(const Vec<D>& world) const { return rotation.transpose() * (world - translation); }
};

/// One collider. Fields are read according to `type`:
///   Box:         center, half_extents (axis aligned)
///   OrientedBox: center, half_extents, rotation (columns = box axes in world frame)
///   Sphere:      center, radius (a circle in 2D)
///   Capsule:     center = segment start, axis_end = segment end, radius
///   HalfPlane:   center = a point on the boundary, normal (unit, pointing out of the solid)
///   Sampled:     field (shared and immutable once added; an edit copies it when shared)
///   Union, Intersection, Subtraction (first minus second), SmoothUnion: composite
/// Operands of a composite are colliders themselves (their materials are not used).
template <int D> struct Collider {
  ShapeType type = ShapeType::Box;
  bool placed = false;  // false while where it was added, still (the world sets it, as below)
  Vec<D> center = Vec<D>::Zero();
  Vec<D> half_extents = Vec<D>::Zero();
  Vec<D> axis_end = Vec<D>::Zero();
  Vec<D> normal = fallback_normal<D>();
  Mat<D> rotation = Mat<D>::Identity();
  float radius = 0.0f;
  std::shared_ptr<const SampledField<D>> field;
  std::shared_ptr<const Composite<D>> composite;
  std::uint32_t material = 0;
  /// Bounds of the solid in the shape's own frame (infinite for a half-plane); derived by
  /// validate_collider.
  Vec<D> shape_min = Vec<D>::Constant(-std::numeric_limits<float>::infinity());
  Vec<D> shape_max = Vec<D>::Constant(std::numeric_limits<float>::infinity());

  // Where the world has put it, set by the world for every substep (not part of the shape):
  /// World-space bounds of everywhere the solid is during this frame: far particles skip it.
  Vec<D> bounds_min = Vec<D>::Constant(-std::numeric_limits<float>::infinity());
  Vec<D> bounds_max = Vec<D>::Constant(std::numeric_limits<float>::infinity());
  Placement<D> placement;       // this substep's (placed only)
  Placement<D> previous;        // the substep before's: their difference is the surface's motion
  float sweep = 0.0f;           // the longest path any point of the surface takes this frame
};

/// Two operands and, for a smooth union, the blend radius: the union's surface rounds off
/// within about `blend` of where the operands meet (polynomial smooth minimum).
template <int D> struct Composite {
  Collider<D> first, second;
  float blend = 0.0f;
};

/// Operands nest at most this deep (a level is one expression, not a recursion bomb).
constexpr int kMaxCompositeDepth = 64;

/// Checks a collider (and its operands) and prepares it to be used: normalises a
/// half-plane's normal, fills the bounds. Throws std::invalid_argument naming the field.
template <int D> void validate_collider(Collider<D>& c, int depth = 0);

/// True when a sphere at x of radius r may touch collider c this frame (it overlaps c's bounds).
template <int D, typename Point> VERLETPP_ALWAYS_INLINE bool may_touch(const Collider<D>& c, const Point& x, float r) {
  return !((x.array() < c.bounds_min.array() - r) || (x.array() > c.bounds_max.array() + r)).any();
}

using Collider2D = Collider<2>;
using Collider3D = Collider<3>;

/// Box SDF in the box frame: exact outside and inside.
template <int D> VERLETPP_ALWAYS_INLINE float box_distance(const Vec<D>& local, const Vec<D>& half) {
  const Vec<D> q = local.cwiseAbs() - half;
  return q.cwiseMax(0.0f).norm() + std::min(q.maxCoeff(), 0.0f);
}

/// Gradient of box_distance. Inside, the nearest face wins (first axis on ties) so the
/// medial axis gets a deterministic normal instead of a zero vector.
template <int D> VERLETPP_ALWAYS_INLINE Vec<D> box_gradient(const Vec<D>& local, const Vec<D>& half) {
  const Vec<D> q = local.cwiseAbs() - half;
  Vec<D> sign;
  for (int k = 0; k < D; ++k) sign[k] = local[k] < 0.0f ? -1.0f : 1.0f;
  const Vec<D> outside = q.cwiseMax(0.0f);
  const float length = outside.norm();
  if (length > 0.0f) return sign.cwiseProduct(outside) / length;
  int axis = 0;
  for (int k = 1; k < D; ++k)
    if (q[k] > q[axis]) axis = k;
  Vec<D> g = Vec<D>::Zero();
  g[axis] = sign[axis];
  return g;
}

/// Unit vector of `v`, or the fallback normal where `v` has no direction.
template <int D> inline Vec<D> direction_or_fallback(const Vec<D>& v) {
  const float length = v.norm();
  if (length > 0.0f && std::isfinite(length)) return v / length;
  return fallback_normal<D>();
}

template <int D> inline Vec<D> closest_on_segment(const Collider<D>& c, const Vec<D>& p) {
  const Vec<D> axis = c.axis_end - c.center;
  const float length2 = axis.squaredNorm();
  const float t = length2 > 0.0f ? std::clamp((p - c.center).dot(axis) / length2, 0.0f, 1.0f) : 0.0f;
  return c.center + t * axis;
}

template <int D> VERLETPP_ALWAYS_INLINE float shape_sample(const Collider<D>& c, const Vec<D>& p, Vec<D>* normal);

/// How far p (in the shape's frame) lies outside the shape's bounds: a lower bound of its
/// distance; -infinity inside them, where the distance may be anything below.
template <int D> inline float bounds_gap(const Collider<D>& c, const Vec<D>& p) {
  const Vec<D> outside = (c.shape_min - p).cwiseMax(p - c.shape_max).cwiseMax(0.0f);
  const float gap = outside.norm();
  return gap > 0.0f ? gap : -std::numeric_limits<float>::infinity();
}

/// The smooth union's weight of the first operand (1 where it is well inside the second).
inline float smooth_weight(float a, float b, float blend) {
  return std::clamp(0.5f + 0.5f * (b - a) / blend, 0.0f, 1.0f);
}

/// A composite's signed distance, and its normal when asked: the active operand's (negated
/// for a subtracted one), or for the smooth union the operands' normals weighted as the
/// smooth minimum weighs them (its exact derivative), normalised. Each operand is sampled
/// once. Union and intersection are exact outside / inside; subtraction and the smooth union
/// are bounds (as every SDF composition is), exact at the surface, which a contact reads.
///
/// The second operand of a union or a subtraction is skipped where its bounds show it cannot
/// change the result (a point outside them is at least that far from it), which keeps a level
/// of many parts at the cost of the parts near each point; the result is the same bits.
/// Out of line (colliders.cpp), so that shape_sample has no recursion and inlines into the
/// contact passes for the primitive shapes (measured: the recursive form cost the reference
/// frame 20%).
template <int D> float composite_sample(ShapeType type, const Composite<D>& parts, const Vec<D>& p, Vec<D>* normal);

/// Signed distance from p (in the shape's own frame) to the shape's surface, and when asked
/// its analytic unit normal (the interpolant's for a sampled field), never zero: degenerate
/// points get a fixed normal.
template <int D> VERLETPP_ALWAYS_INLINE float shape_sample(const Collider<D>& c, const Vec<D>& p, Vec<D>* normal) {
  switch (c.type) {
    case ShapeType::Box:
      if (normal) *normal = box_gradient<D>(p - c.center, c.half_extents);
      return box_distance<D>(p - c.center, c.half_extents);
    case ShapeType::OrientedBox: {
      const Vec<D> local = c.rotation.transpose() * (p - c.center);
      if (normal) *normal = c.rotation * box_gradient<D>(local, c.half_extents);
      return box_distance<D>(local, c.half_extents);
    }
    case ShapeType::Sphere:
      if (normal) *normal = direction_or_fallback<D>(Vec<D>(p - c.center));
      return (p - c.center).norm() - c.radius;
    case ShapeType::Capsule: {
      const Vec<D> away = p - closest_on_segment(c, p);
      if (normal) *normal = direction_or_fallback<D>(away);
      return away.norm() - c.radius;
    }
    case ShapeType::HalfPlane:
      if (normal) *normal = c.normal;
      return (p - c.center).dot(c.normal);
    case ShapeType::Sampled: {
      const float d = c.field->sample(p, normal);
      if (normal) *normal = direction_or_fallback<D>(*normal);
      return d;
    }
    case ShapeType::Union:
    case ShapeType::Intersection:
    case ShapeType::Subtraction:
    case ShapeType::SmoothUnion:
      return composite_sample<D>(c.type, *c.composite, p, normal);
  }
  if (normal) *normal = fallback_normal<D>();
  return std::numeric_limits<float>::infinity();
}

template <int D> inline float shape_distance(const Collider<D>& c, const Vec<D>& p) {
  return shape_sample<D>(c, p, nullptr);
}

/// The world point p's signed distance to the collider where it is now, and its outward unit
/// normal there when asked.
template <int D> VERLETPP_ALWAYS_INLINE float sample(const Collider<D>& c, const Vec<D>& p, Vec<D>* normal) {
  if (!c.placed) return shape_sample<D>(c, p, normal);
  const float d = shape_sample<D>(c, c.placement.to_local(p), normal);
  if (normal) *normal = c.placement.rotation * *normal;
  return d;
}

/// Signed distance from the world point p to the collider's surface, where it is now.
template <int D> VERLETPP_ALWAYS_INLINE float distance(const Collider<D>& c, const Vec<D>& p) { return sample<D>(c, p, nullptr); }

/// The outward unit normal at the world point p, where the collider is now.
template <int D> VERLETPP_ALWAYS_INLINE Vec<D> gradient(const Collider<D>& c, const Vec<D>& p) {
  Vec<D> normal;
  sample<D>(c, p, &normal);
  return normal;
}

/// How far the collider's material at the world point p moved this substep (zero when still):
/// a contact works on the particle's displacement relative to it.
template <int D> VERLETPP_ALWAYS_INLINE Vec<D> surface_motion(const Collider<D>& c, const Vec<D>& p) {
  return c.placed ? Vec<D>(p - c.previous.to_world(c.placement.to_local(p))) : Vec<D>::Zero();
}

/// Central-difference gradient of any SDF, normalised; the fallback for shapes without an
/// analytic gradient and the reference the analytic ones are tested against.
template <int D, typename Sdf>
inline Vec<D> central_difference_gradient(const Sdf& sdf, const Vec<D>& p, float step = 1e-3f) {
  Vec<D> g;
  for (int k = 0; k < D; ++k) {
    Vec<D> offset = Vec<D>::Zero();
    offset[k] = step;
    g[k] = (sdf(p + offset) - sdf(p - offset)) / (2.0f * step);
  }
  return direction_or_fallback<D>(g);
}

}  // namespace verletpp
