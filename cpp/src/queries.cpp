// Spatial queries (queries.h): a grid of the particles as they are now, then each query
// visits only the cells it can reach. Rays walk the grid cell by cell (Amanatides and Woo
// 1987) and sphere-trace the colliders' SDFs.
#include <algorithm>
#include <array>
#include <cmath>
#include <stdexcept>

#include "parallel.h"
#include "particle_index.h"
#include "validate.h"
#include "verletpp/world.h"

namespace verletpp {
namespace {

constexpr int kMaxTraceSteps = 256;

template <int D> Vec<D> point_at(const float* data, std::size_t q, const char* name) {
  Vec<D> v = row<D>(data, q);
  for (int k = 0; k < D; ++k) require_coordinate(v[k], element(name, q));
  return v;
}

/// Two passes over the queries (count, then fill), `test(q, visit)` calling visit(row) for
/// each particle query q finds; ids ascending within a query.
template <int D, typename Test>
QueryHits collect(const Particles<D>& p, std::size_t count, int threads, Test&& test) {
  QueryHits hits;
  hits.offsets.assign(count + 1, 0);
  parallel_for(static_cast<std::int64_t>(count), threads, [&](std::int64_t q) {
    std::int64_t found = 0;
    test(q, [&](std::uint32_t) { ++found; });
    hits.offsets[q + 1] = found;
  }, Work::Heavy);
  for (std::size_t q = 0; q < count; ++q) hits.offsets[q + 1] += hits.offsets[q];
  hits.ids.resize(static_cast<std::size_t>(hits.offsets[count]));
  parallel_for(static_cast<std::int64_t>(count), threads, [&](std::int64_t q) {
    std::int64_t at = hits.offsets[q];
    test(q, [&](std::uint32_t row) { hits.ids[at++] = p.ids.id_of(row); });
    std::sort(hits.ids.begin() + hits.offsets[q], hits.ids.begin() + hits.offsets[q + 1]);
  }, Work::Heavy);
  return hits;
}

/// Where the ray o + t d (d unit) first reaches collider c within [0, limit] (infinity if
/// it does not): sphere tracing inside its bounds (an SDF never overestimates the distance
/// to its surface, so a step of that length never passes it).
template <int D> float trace_collider(const Collider<D>& c, const Vec<D>& o, const Vec<D>& d, float limit) {
  auto [enter, leave] = slab<D>(o, d, c.bounds_min, c.bounds_max);
  float t = std::max(enter, 0.0f);
  leave = std::min(leave, limit);
  for (int i = 0; i < kMaxTraceSteps && t <= leave; ++i) {
    const float gap = distance<D>(c, Vec<D>(o + t * d));
    if (gap <= 1e-5f * (1.0f + t)) return t;
    t += gap;
  }
  return std::numeric_limits<float>::infinity();
}

template <int D> RayHit<D> collider_hit(const Collider<D>& c, std::size_t index, const Vec<D>& o, const Vec<D>& d, float t) {
  RayHit<D> hit;
  hit.collider = static_cast<std::int64_t>(index);
  hit.distance = t;
  hit.point = o + t * d;
  hit.normal = gradient<D>(c, hit.point);
  return hit;
}

template <int D> RayHit<D> particle_hit(const Particles<D>& p, std::uint32_t r, const Vec<D>& o, const Vec<D>& d, float t) {
  RayHit<D> hit;
  hit.particle = p.ids.id_of(r);
  hit.distance = t;
  hit.point = o + t * d;
  hit.normal = direction_or_fallback<D>(Vec<D>(hit.point - row<D>(p.position.data(), r)));
  return hit;
}

/// Checks rays as raycast and raycast_all take them.
template <int D> void require_rays(const float* origins, const float* directions, std::size_t count, float max_distance) {
  require(std::isfinite(max_distance) && max_distance >= 0.0f && max_distance <= kMaxCoordinate,
          "max_distance must be finite and in [0, " + number(kMaxCoordinate) + "], got " + number(max_distance));
  for (std::size_t q = 0; q < count; ++q) {
    point_at<D>(origins, q, "origins");
    const Vec<D> d = point_at<D>(directions, q, "directions");
    require(d.squaredNorm() > 0.0f, element("directions", q) + " must not be zero");
  }
}

}  // namespace

// A query reads no velocity; a grid needs finite positions.
template <int D> ParticleIndex<D> World<D>::query_index(QueryFilter filter) const {
  require_finite_motion(/*velocities=*/false);
  return ParticleIndex<D>(particles_, max_radius_, filter, thread_count());
}

template <int D> QueryHits World<D>::query_point(const float* points, std::size_t count, QueryFilter filter) const {
  for (std::size_t q = 0; q < count; ++q) point_at<D>(points, q, "points");
  const ParticleIndex<D> index = query_index(filter);
  return collect<D>(particles_, count, thread_count(), [&](std::int64_t q, auto&& visit) {
    const Vec<D> x = row<D>(points, q);
    index.each_in_box(x.array() - index.reach(), x.array() + index.reach(), [&](std::uint32_t r) {
      const float radius = particles_.radius[r];
      if ((row<D>(particles_.position.data(), r) - x).squaredNorm() <= radius * radius) visit(r);
    });
  });
}

template <int D>
QueryHits World<D>::query_radius(const float* centres, std::size_t count, float radius, QueryFilter filter) const {
  require(std::isfinite(radius) && radius >= 0.0f && radius <= kMaxCoordinate,
          "radius must be finite and in [0, " + number(kMaxCoordinate) + "], got " + number(radius));
  for (std::size_t q = 0; q < count; ++q) point_at<D>(centres, q, "centres");
  const ParticleIndex<D> index = query_index(filter);
  return collect<D>(particles_, count, thread_count(), [&](std::int64_t q, auto&& visit) {
    const Vec<D> c = row<D>(centres, q);
    const float reach = radius + index.reach();
    index.each_in_box(c.array() - reach, c.array() + reach, [&](std::uint32_t r) {
      const float within = radius + particles_.radius[r];
      if ((row<D>(particles_.position.data(), r) - c).squaredNorm() <= within * within) visit(r);
    });
  });
}

template <int D>
QueryHits World<D>::query_box(const float* lo, const float* hi, std::size_t count, QueryFilter filter) const {
  for (std::size_t q = 0; q < count; ++q) {
    const Vec<D> a = point_at<D>(lo, q, "lo"), b = point_at<D>(hi, q, "hi");
    require((a.array() <= b.array()).all(), element("lo", q) + " must not exceed hi on any axis");
  }
  const ParticleIndex<D> index = query_index(filter);
  return collect<D>(particles_, count, thread_count(), [&](std::int64_t q, auto&& visit) {
    const Vec<D> a = row<D>(lo, q), b = row<D>(hi, q);
    index.each_in_box(a.array() - index.reach(), b.array() + index.reach(), [&](std::uint32_t r) {
      const Vec<D> x = row<D>(particles_.position.data(), r);
      const float radius = particles_.radius[r];
      if ((x.cwiseMax(a).cwiseMin(b) - x).squaredNorm() <= radius * radius) visit(r);
    });
  });
}

template <int D>
void World<D>::nearest(const float* points, std::size_t count, int k, std::int64_t* ids, float* distances,
                       QueryFilter filter) const {
  require(k >= 1 && k <= 4096, "k must be in [1, 4096], got " + std::to_string(k));
  for (std::size_t q = 0; q < count; ++q) point_at<D>(points, q, "points");
  const ParticleIndex<D> index = query_index(filter);
  const Grid<D>& grid = index.grid();
  std::int64_t widest = 0;
  for (int a = 0; a < D; ++a) widest = std::max<std::int64_t>(widest, grid.dims[a]);
  parallel_for(static_cast<std::int64_t>(count), thread_count(), [&](std::int64_t q) {
    const Vec<D> x = row<D>(points, q);
    std::vector<std::pair<float, std::int64_t>> best;  // (distance, id), ascending, at most k
    best.reserve(static_cast<std::size_t>(k) + 1);
    std::array<std::int64_t, D> centre = index.coords(x);
    for (int a = 0; a < D; ++a) centre[a] = std::clamp<std::int64_t>(centre[a], 0, grid.dims[a] - 1);
    for (std::int64_t ring = 0; ring <= widest && particles_.size() > 0; ++ring) {
      std::array<std::int64_t, D> lo{}, hi{};
      for (int a = 0; a < D; ++a) lo[a] = centre[a] - ring, hi[a] = centre[a] + ring;
      index.each_in_cells(lo, hi, [&](std::uint32_t r) {
        // Only this ring's cells: the inner ones were visited before.
        const std::array<std::int64_t, D> c = index.coords(row<D>(particles_.position.data(), r));
        std::int64_t chebyshev = 0;
        for (int a = 0; a < D; ++a)
          chebyshev = std::max(chebyshev, std::abs(std::clamp<std::int64_t>(c[a], 0, grid.dims[a] - 1) - centre[a]));
        if (chebyshev != ring) return;
        const std::pair<float, std::int64_t> entry{(row<D>(particles_.position.data(), r) - x).norm() - particles_.radius[r],
                                                   particles_.ids.id_of(r)};
        if (best.size() == static_cast<std::size_t>(k) && !(entry < best.back())) return;
        best.insert(std::upper_bound(best.begin(), best.end(), entry), entry);
        if (best.size() > static_cast<std::size_t>(k)) best.pop_back();
      });
      if (best.size() < static_cast<std::size_t>(k)) continue;
      // Every particle of a farther ring has its centre outside this ring's box of cells.
      float gap = std::numeric_limits<float>::infinity();
      for (int a = 0; a < D; ++a) {
        const float box_lo = static_cast<float>(grid.origin[a] + (lo[a]) * double(grid.cell_size));
        const float box_hi = static_cast<float>(grid.origin[a] + (hi[a] + 1) * double(grid.cell_size));
        gap = std::min({gap, x[a] - box_lo, box_hi - x[a]});
      }
      if (gap - index.reach() > best.back().first) break;
    }
    for (int j = 0; j < k; ++j) {
      const bool have = j < static_cast<int>(best.size());
      ids[q * k + j] = have ? best[j].second : -1;
      distances[q * k + j] = have ? best[j].first : std::numeric_limits<float>::infinity();
    }
  }, Work::Heavy);
}

template <int D>
std::vector<RayHit<D>> World<D>::raycast(const float* origins, const float* directions, std::size_t count,
                                         float max_distance, QueryFilter filter) const {
  require_rays<D>(origins, directions, count, max_distance);
  const ParticleIndex<D> index = query_index(filter);
  std::vector<RayHit<D>> hits(count);
  parallel_for(static_cast<std::int64_t>(count), thread_count(), [&](std::int64_t q) {
    const Vec<D> o = row<D>(origins, q);
    const Vec<D> d = Vec<D>(row<D>(directions, q)).normalized();
    RayHit<D>& hit = hits[q];
    float best = max_distance;
    index.walk_ray(o, d, max_distance, 0.0f, [&](std::uint32_t r, float t) {
      const std::int64_t id = particles_.ids.id_of(r);
      if (t < best || (t == best && (hit.particle < 0 || id < hit.particle))) {  // ties: lower id
        best = t;
        hit = particle_hit<D>(particles_, r, o, d, t);
      }
      return best;
    });
    for (std::size_t ci = 0; ci < colliders_.size(); ++ci) {
      const float t = trace_collider<D>(colliders_[ci], o, d, best);
      if (t < best || (t == best && hit.particle < 0 && hit.collider < 0)) {
        best = t;
        hit = collider_hit<D>(colliders_[ci], ci, o, d, t);
      }
    }
  }, Work::Heavy);
  return hits;
}

template <int D>
RayHitList<D> World<D>::raycast_all(const float* origins, const float* directions, std::size_t count,
                                    float max_distance, QueryFilter filter) const {
  require_rays<D>(origins, directions, count, max_distance);
  const ParticleIndex<D> index = query_index(filter);
  std::vector<std::vector<RayHit<D>>> per_ray(count);
  parallel_for(static_cast<std::int64_t>(count), thread_count(), [&](std::int64_t q) {
    const Vec<D> o = row<D>(origins, q);
    const Vec<D> d = Vec<D>(row<D>(directions, q)).normalized();
    std::vector<std::pair<std::uint32_t, float>> rows;  // a particle may come more than once
    index.walk_ray(o, d, max_distance, 0.0f, [&](std::uint32_t r, float t) {
      rows.emplace_back(r, t);
      return max_distance;
    });
    std::sort(rows.begin(), rows.end());
    rows.erase(std::unique(rows.begin(), rows.end(), [](const auto& a, const auto& b) { return a.first == b.first; }),
               rows.end());
    std::vector<RayHit<D>>& hits = per_ray[q];
    for (const auto& [r, t] : rows) hits.push_back(particle_hit<D>(particles_, r, o, d, t));
    for (std::size_t ci = 0; ci < colliders_.size(); ++ci) {
      const float t = trace_collider<D>(colliders_[ci], o, d, max_distance);
      if (t <= max_distance) hits.push_back(collider_hit<D>(colliders_[ci], ci, o, d, t));
    }
    // Nearest first; ties: particles by id, then colliders by index.
    std::sort(hits.begin(), hits.end(), [](const RayHit<D>& a, const RayHit<D>& b) {
      if (a.distance != b.distance) return a.distance < b.distance;
      if ((a.particle >= 0) != (b.particle >= 0)) return a.particle >= 0;
      return a.particle >= 0 ? a.particle < b.particle : a.collider < b.collider;
    });
  }, Work::Heavy);
  RayHitList<D> list;
  list.offsets.assign(count + 1, 0);
  for (std::size_t q = 0; q < count; ++q) list.offsets[q + 1] = list.offsets[q] + static_cast<std::int64_t>(per_ray[q].size());
  list.hits.reserve(static_cast<std::size_t>(list.offsets[count]));
  for (const std::vector<RayHit<D>>& hits : per_ray) list.hits.insert(list.hits.end(), hits.begin(), hits.end());
  return list;
}

#define VERLETPP_INSTANTIATE(D)                                                                                \
  template QueryHits World<D>::query_point(const float*, std::size_t, QueryFilter) const;                      \
  template QueryHits World<D>::query_radius(const float*, std::size_t, float, QueryFilter) const;              \
  template QueryHits World<D>::query_box(const float*, const float*, std::size_t, QueryFilter) const;          \
  template void World<D>::nearest(const float*, std::size_t, int, std::int64_t*, float*, QueryFilter) const;   \
  template std::vector<RayHit<D>> World<D>::raycast(const float*, const float*, std::size_t, float, QueryFilter) const; \
  template RayHitList<D> World<D>::raycast_all(const float*, const float*, std::size_t, float, QueryFilter) const;
VERLETPP_INSTANTIATE(2)
VERLETPP_INSTANTIATE(3)
#undef VERLETPP_INSTANTIATE

}  // namespace verletpp
