#pragma once
/// Spatial queries, batched: which particles contain a point, overlap a ball or a box, the k
/// nearest, and what a ray hits first (particles and colliders). Answered from a grid of the
/// particles built from their positions at the call (no scan of every particle per query).
#include <cstdint>
#include <limits>
#include <vector>

#include "verletpp/math.h"

namespace verletpp {

/// Which particles a query sees: those whose collision group shares a bit with `mask` and
/// whose collision mask shares a bit with `group` (Box2D's rule; all bits: every particle).
struct QueryFilter {
  std::uint32_t group = 0xffffffffu;
  std::uint32_t mask = 0xffffffffu;
};

/// Particle ids per query, as CSR: query q's ids are ids[offsets[q] .. offsets[q + 1]),
/// ascending.
struct QueryHits {
  std::vector<std::int64_t> offsets{0};
  std::vector<std::int64_t> ids;
};

/// A ray's first hit: a particle (its id) or a collider (its index), or neither (distance
/// infinite). `normal` points out of what was hit.
template <int D> struct RayHit {
  std::int64_t particle = -1;
  std::int64_t collider = -1;
  float distance = std::numeric_limits<float>::infinity();
  Vec<D> point = Vec<D>::Zero();
  Vec<D> normal = Vec<D>::Zero();
};

/// Every hit along each ray, as CSR: ray q's are hits[offsets[q] .. offsets[q + 1]), nearest
/// first (ties: particles by id, then colliders by index); a collider once, where the ray
/// first reaches it.
template <int D> struct RayHitList {
  std::vector<std::int64_t> offsets{0};
  std::vector<RayHit<D>> hits;
};

}  // namespace verletpp
