#pragma once
/// Static colliders described by signed distance fields (negative inside).
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>

#include "verletpp/math.h"

namespace verletpp {

enum class ShapeType : std::uint8_t { Box, OrientedBox, Sphere, Capsule, HalfPlane };

/// One collider. Fields are read according to `type`:
///   Box:         center, half_extents (axis aligned)
///   OrientedBox: center, half_extents, rotation (columns = box axes in world frame)
///   Sphere:      center, radius (a circle in 2D)
///   Capsule:     center = segment start, axis_end = segment end, radius
///   HalfPlane:   center = a point on the boundary, normal (unit, pointing out of the solid)
template <int D> struct Collider {
  ShapeType type = ShapeType::Box;
  Vec<D> center = Vec<D>::Zero();
  Vec<D> half_extents = Vec<D>::Zero();
  Vec<D> axis_end = Vec<D>::Zero();
  Vec<D> normal = fallback_normal<D>();
  Mat<D> rotation = Mat<D>::Identity();
  float radius = 0.0f;
  std::uint32_t material = 0;
  /// World-space bounds of the solid (infinite for a half-plane), used to skip far particles.
  Vec<D> bounds_min = Vec<D>::Constant(-std::numeric_limits<float>::infinity());
  Vec<D> bounds_max = Vec<D>::Constant(std::numeric_limits<float>::infinity());
};

/// Fills bounds_min / bounds_max from the shape.
template <int D> void update_bounds(Collider<D>& c);

/// True when a sphere at x of radius r may touch collider c (it overlaps c's bounds).
template <int D, typename Point> inline bool may_touch(const Collider<D>& c, const Point& x, float r) {
  return !((x.array() < c.bounds_min.array() - r) || (x.array() > c.bounds_max.array() + r)).any();
}

using Collider2D = Collider<2>;
using Collider3D = Collider<3>;

/// Box SDF in the box frame: exact outside and inside.
template <int D> inline float box_distance(const Vec<D>& local, const Vec<D>& half) {
  const Vec<D> q = local.cwiseAbs() - half;
  return q.cwiseMax(0.0f).norm() + std::min(q.maxCoeff(), 0.0f);
}

/// Gradient of box_distance. Inside, the nearest face wins (first axis on ties) so the
/// medial axis gets a deterministic normal instead of a zero vector.
template <int D> inline Vec<D> box_gradient(const Vec<D>& local, const Vec<D>& half) {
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

/// Signed distance from p to the collider's surface.
template <int D> inline float distance(const Collider<D>& c, const Vec<D>& p) {
  switch (c.type) {
    case ShapeType::Box:
      return box_distance<D>(p - c.center, c.half_extents);
    case ShapeType::OrientedBox:
      return box_distance<D>(c.rotation.transpose() * (p - c.center), c.half_extents);
    case ShapeType::Sphere:
      return (p - c.center).norm() - c.radius;
    case ShapeType::Capsule:
      return (p - closest_on_segment(c, p)).norm() - c.radius;
    case ShapeType::HalfPlane:
      return (p - c.center).dot(c.normal);
  }
  return std::numeric_limits<float>::infinity();
}

/// Analytic unit gradient of distance(); never zero (degenerate points get a fixed normal).
template <int D> inline Vec<D> gradient(const Collider<D>& c, const Vec<D>& p) {
  switch (c.type) {
    case ShapeType::Box:
      return box_gradient<D>(p - c.center, c.half_extents);
    case ShapeType::OrientedBox:
      return c.rotation * box_gradient<D>(c.rotation.transpose() * (p - c.center), c.half_extents);
    case ShapeType::Sphere:
      return direction_or_fallback<D>(p - c.center);
    case ShapeType::Capsule:
      return direction_or_fallback<D>(p - closest_on_segment(c, p));
    case ShapeType::HalfPlane:
      return c.normal;
  }
  return fallback_normal<D>();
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
