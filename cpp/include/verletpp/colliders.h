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
  Vec<D> center = Vec<D>::Zero();
  Vec<D> half_extents = Vec<D>::Zero();
  Vec<D> axis_end = Vec<D>::Zero();
  Vec<D> normal = fallback_normal<D>();
  Mat<D> rotation = Mat<D>::Identity();
  float radius = 0.0f;
  std::shared_ptr<const SampledField<D>> field;
  std::shared_ptr<const Composite<D>> composite;
  std::uint32_t material = 0;
  /// World-space bounds of the solid (infinite for a half-plane), used to skip far particles.
  Vec<D> bounds_min = Vec<D>::Constant(-std::numeric_limits<float>::infinity());
  Vec<D> bounds_max = Vec<D>::Constant(std::numeric_limits<float>::infinity());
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

template <int D> inline float distance(const Collider<D>& c, const Vec<D>& p);
template <int D> inline Vec<D> gradient(const Collider<D>& c, const Vec<D>& p);

/// The smooth union's weight of the first operand (1 where it is well inside the second).
inline float smooth_weight(float a, float b, float blend) {
  return std::clamp(0.5f + 0.5f * (b - a) / blend, 0.0f, 1.0f);
}

/// Signed distance of a composite. Union and intersection are exact outside / inside;
/// subtraction and the smooth union are bounds (as every SDF composition is), which is all
/// a contact needs near the surface.
template <int D> inline float composite_distance(ShapeType type, const Composite<D>& parts, const Vec<D>& p) {
  const float a = distance<D>(parts.first, p), b = distance<D>(parts.second, p);
  switch (type) {
    case ShapeType::Union: return std::min(a, b);
    case ShapeType::Intersection: return std::max(a, b);
    case ShapeType::Subtraction: return std::max(a, -b);
    default: {
      const float h = smooth_weight(a, b, parts.blend);
      return b + h * (a - b) - parts.blend * h * (1.0f - h);
    }
  }
}

/// Gradient of composite_distance: the active operand's, or for the smooth union the
/// weighted sum of both (the smooth minimum's exact derivative), normalised.
template <int D> inline Vec<D> composite_gradient(ShapeType type, const Composite<D>& parts, const Vec<D>& p) {
  const float a = distance<D>(parts.first, p), b = distance<D>(parts.second, p);
  switch (type) {
    case ShapeType::Union: return a <= b ? gradient<D>(parts.first, p) : gradient<D>(parts.second, p);
    case ShapeType::Intersection: return a >= b ? gradient<D>(parts.first, p) : gradient<D>(parts.second, p);
    case ShapeType::Subtraction: return a >= -b ? gradient<D>(parts.first, p) : Vec<D>(-gradient<D>(parts.second, p));
    default: {
      const float h = smooth_weight(a, b, parts.blend);
      Vec<D> g = Vec<D>::Zero();
      if (h > 0.0f) g += h * gradient<D>(parts.first, p);
      if (h < 1.0f) g += (1.0f - h) * gradient<D>(parts.second, p);
      const float length = g.norm();
      return length > 0.0f ? Vec<D>(g / length) : fallback_normal<D>();
    }
  }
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
    case ShapeType::Sampled:
      return c.field->sample(p, nullptr);
    case ShapeType::Union:
    case ShapeType::Intersection:
    case ShapeType::Subtraction:
    case ShapeType::SmoothUnion:
      return composite_distance<D>(c.type, *c.composite, p);
  }
  return std::numeric_limits<float>::infinity();
}

/// Analytic unit gradient of distance() (of the interpolant for a sampled field); never zero (degenerate points get a fixed normal).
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
    case ShapeType::Sampled: {
      Vec<D> g;
      c.field->sample(p, &g);
      return direction_or_fallback<D>(g);
    }
    case ShapeType::Union:
    case ShapeType::Intersection:
    case ShapeType::Subtraction:
    case ShapeType::SmoothUnion:
      return composite_gradient<D>(c.type, *c.composite, p);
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
