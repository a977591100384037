#pragma once
// The response of one contact, shared by particle pairs and particle-collider contacts.
#include <algorithm>
#include <cmath>

#include "verletpp/material.h"
#include "verletpp/math.h"

namespace verletpp {

/// What a contact does to the relative motion of its two sides.
/// `correction` moves positions (and displacements: x_prev stays put, as in Verlet);
/// `velocity_change` moves displacements only (restitution changes speed, not place).
template <int D> struct ContactResponse {
  Vec<D> correction;
  Vec<D> velocity_change;
  bool has_velocity_change = false;
};

/// `relative` is the relative displacement of this substep (side a minus side b), `n` the
/// unit normal from b to a, `depth` > 0 the overlap. `threshold` (restitution threshold)
/// and `push_limit` (max push speed) are in displacement units (speed * h).
///  - Normal: push apart by exactly `depth`, which leaves the pair touching.
///  - Friction: Coulomb on positions. The normal push is the impulse proxy, so the
///    tangential relative displacement is cut by at most friction * depth (static
///    friction when that covers it all, sliding otherwise).
///  - Velocity: plain Verlet turns the whole push into separating speed (depth / h), so an
///    overlap made by stacking or spawning would launch the pair. The separating normal
///    displacement after the push is therefore capped at `push_limit` (as Box2D caps its
///    push-out speed), or set to -e times the approach when the pair approached faster
///    than the threshold (restitution).
template <int D>
inline ContactResponse<D> contact_response(const Vec<D>& relative, const Vec<D>& n, float depth,
                                           const ContactMaterial& material, float threshold, float push_limit) {
  ContactResponse<D> response;
  response.correction = depth * n;
  const float approach = relative.dot(n);
  if (material.friction > 0.0f) {
    const Vec<D> tangential = relative - approach * n;
    const float slide = tangential.norm();
    if (slide > 0.0f) response.correction -= tangential * std::min(1.0f, material.friction * depth / slide);
  }
  const float after = approach + depth;
  const bool bounce = material.restitution > 0.0f && approach < -threshold;
  const float target = bounce ? -material.restitution * approach : std::min(after, push_limit);
  if (target != after) {
    response.velocity_change = (target - after) * n;
    response.has_velocity_change = true;
  }
  return response;
}

/// Applies a response to side a (weight share `sa`) and side b (share `sb`, opposite sign).
template <int D, typename XA, typename DA, typename XB, typename DB>
inline void apply_pair_response(const ContactResponse<D>& r, float sa, float sb, XA&& xa, DA&& da,
                                XB&& xb, DB&& db) {
  xa += sa * r.correction;
  da += sa * r.correction;
  xb -= sb * r.correction;
  db -= sb * r.correction;
  if (r.has_velocity_change) {
    da += sa * r.velocity_change;
    db -= sb * r.velocity_change;
  }
}

/// A deterministic separation direction for two coincident centres, a function of the
/// two rows only (so grid and brute force agree), spread over all directions so a
/// stack of coincident particles fans out instead of lining up.
template <int D> inline Vec<D> coincident_direction(std::uint64_t a, std::uint64_t b) {
  std::uint64_t h = (a * 0x9E3779B97F4A7C15ull) ^ (b + 0x632BE59BD9B4E019ull);
  h ^= h >> 31;
  h *= 0xBF58476D1CE4E5B9ull;
  h ^= h >> 29;
  Vec<D> v;
  for (int k = 0; k < D; ++k) {
    v[k] = static_cast<float>(static_cast<std::int32_t>(h & 0xFFFFu) - 32768);
    h >>= 16;
  }
  const float length = v.norm();
  return length > 0.0f ? Vec<D>(v / length) : fallback_normal<D>();
}

/// The unit normal from b to a for centres `delta` = x_a - x_b apart (`distance` = |delta|),
/// rows ra < rb; coincident centres get coincident_direction(ra, rb).
template <int D>
inline Vec<D> pair_normal(const Vec<D>& delta, float distance, std::uint64_t ra, std::uint64_t rb) {
  return distance > 0.0f ? Vec<D>(delta * (1.0f / distance)) : coincident_direction<D>(ra, rb);  // one division
}

}  // namespace verletpp
