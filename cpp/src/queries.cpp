// Spatial queries (queries.h): a grid of the particles as they are now, then each query
// visits only the cells it can reach. Rays walk the grid cell by cell (Amanatides and Woo
// 1987) and sphere-trace the colliders' SDFs.
#include <algorithm>
#include <array>
#include <cmath>
#include <stdexcept>

#include "parallel.h"
#include "validate.h"
#include "verletpp/world.h"

namespace verletpp {
namespace {

constexpr int kMaxTraceSteps = 256;

template <int D> class ParticleIndex {
 public:
  ParticleIndex(const Particles<D>& p, float max_radius, QueryFilter filter, int threads) : p_(p), filter_(filter) {
    reach_ = max_radius;
    build_grid<D>(grid_, p.position.data(), p.size(), std::max(2.0f * max_radius, 1e-6f), 0.0f, threads);
  }

  bool sees(std::size_t row) const {
    return (p_.collision_group[row] & filter_.mask) && (filter_.group & p_.collision_mask[row]);
  }
  float reach() const { return reach_; }
  float cell() const { return grid_.cell_size; }
  const Grid<D>& grid() const { return grid_; }

  /// Cell coordinates of x (unclamped).
  std::array<std::int64_t, D> coords(const Vec<D>& x) const {
    std::array<std::int64_t, D> c{};
    for (int k = 0; k < D; ++k) c[k] = static_cast<std::int64_t>(std::floor((double(x[k]) - grid_.origin[k]) * grid_.inverse_cell));
    return c;
  }

  /// visit(row) for the particles of every cell in [a, b] (clamped), cell by cell.
  template <typename Visit>
  void each_in_cells(std::array<std::int64_t, D> a, std::array<std::int64_t, D> b, Visit&& visit) const {
    if (p_.size() == 0) return;
    for (int k = 0; k < D; ++k) {
      a[k] = std::max<std::int64_t>(a[k], 0), b[k] = std::min<std::int64_t>(b[k], grid_.dims[k] - 1);
      if (a[k] > b[k]) return;
    }
    std::array<std::int64_t, D> c = a;
    for (;;) {
      std::int64_t at = 0;
      for (int k = 0; k < D; ++k) at = at * grid_.dims[k] + c[k];
      for (std::uint32_t s = grid_.cell_begin[at]; s < grid_.cell_begin[at + 1]; ++s) {
        const std::uint32_t row = grid_.sorted[s];
        if (sees(row)) visit(row);
      }
      int k = D - 1;
      for (; k >= 0; --k) {
        if (++c[k] <= b[k]) break;
        c[k] = a[k];
      }
      if (k < 0) return;
    }
  }

  /// visit(row) for the particles whose centre may lie in the box [lo, hi].
  template <typename Visit> void each_in_box(const Vec<D>& lo, const Vec<D>& hi, Visit&& visit) const {
    each_in_cells(coords(lo), coords(hi), visit);
  }

 private:
  const Particles<D>& p_;
  QueryFilter filter_;
  Grid<D> grid_;
  float reach_ = 0.0f;
};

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

/// Where the ray o + t d (d unit) is inside the box [lo, hi]: [enter, leave], empty if enter > leave.
template <int D> std::pair<float, float> slab(const Vec<D>& o, const Vec<D>& d, const Vec<D>& lo, const Vec<D>& hi) {
  float enter = -std::numeric_limits<float>::infinity(), leave = std::numeric_limits<float>::infinity();
  for (int k = 0; k < D; ++k) {
    if (d[k] == 0.0f) {
      if (o[k] < lo[k] || o[k] > hi[k]) return {1.0f, 0.0f};
      continue;
    }
    float a = (lo[k] - o[k]) / d[k], b = (hi[k] - o[k]) / d[k];
    if (a > b) std::swap(a, b);
    enter = std::max(enter, a), leave = std::min(leave, b);
  }
  return {enter, leave};
}

}  // namespace

template <int D> QueryHits World<D>::query_point(const float* points, std::size_t count, QueryFilter filter) const {
  for (std::size_t q = 0; q < count; ++q) point_at<D>(points, q, "points");
  const ParticleIndex<D> index(particles_, max_radius_, filter, thread_count());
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
  const ParticleIndex<D> index(particles_, max_radius_, filter, thread_count());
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
  const ParticleIndex<D> index(particles_, max_radius_, filter, thread_count());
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
  const ParticleIndex<D> index(particles_, max_radius_, filter, thread_count());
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
  require(std::isfinite(max_distance) && max_distance >= 0.0f && max_distance <= kMaxCoordinate,
          "max_distance must be finite and in [0, " + number(kMaxCoordinate) + "], got " + number(max_distance));
  for (std::size_t q = 0; q < count; ++q) {
    point_at<D>(origins, q, "origins");
    const Vec<D> d = point_at<D>(directions, q, "directions");
    require(d.squaredNorm() > 0.0f, element("directions", q) + " must not be zero");
  }
  const ParticleIndex<D> index(particles_, max_radius_, filter, thread_count());
  const Grid<D>& grid = index.grid();
  std::vector<RayHit<D>> hits(count);
  parallel_for(static_cast<std::int64_t>(count), thread_count(), [&](std::int64_t q) {
    const Vec<D> o = row<D>(origins, q);
    const Vec<D> d = Vec<D>(row<D>(directions, q)).normalized();
    RayHit<D>& hit = hits[q];
    float best = max_distance;
    // Particles: walk the cells of the grid grown by one cell (every sphere lies inside it),
    // testing each cell's neighbours, until the best hit is closer than the cell's exit.
    if (particles_.size() > 0) {
      const float cell = grid.cell_size;
      Vec<D> lo, hi;
      for (int a = 0; a < D; ++a) lo[a] = grid.origin[a] - cell, hi[a] = grid.origin[a] + (grid.dims[a] + 1) * cell;
      auto [enter, leave] = slab<D>(o, d, lo, hi);
      enter = std::max(enter, 0.0f), leave = std::min(leave, max_distance);
      if (enter <= leave) {
        const Vec<D> start = o + enter * d;
        std::array<std::int64_t, D> c = index.coords(start), step{};
        Vec<D> next, delta;
        for (int a = 0; a < D; ++a) {
          c[a] = std::clamp<std::int64_t>(c[a], -1, grid.dims[a]);
          step[a] = d[a] > 0.0f ? 1 : -1;
          const float boundary = grid.origin[a] + (c[a] + (d[a] > 0.0f ? 1 : 0)) * cell;
          next[a] = d[a] != 0.0f ? enter + (boundary - start[a]) / d[a] : std::numeric_limits<float>::infinity();
          delta[a] = d[a] != 0.0f ? cell / std::abs(d[a]) : std::numeric_limits<float>::infinity();
        }
        for (int guard = 0; guard < 1 << 24; ++guard) {
          std::array<std::int64_t, D> a0{}, b0{};
          for (int a = 0; a < D; ++a) a0[a] = c[a] - 1, b0[a] = c[a] + 1;
          index.each_in_cells(a0, b0, [&](std::uint32_t r) {
            const Vec<D> m = o - row<D>(particles_.position.data(), r);
            const float radius = particles_.radius[r];
            const float b = m.dot(d), cc = m.squaredNorm() - radius * radius;
            if (cc > 0.0f && b > 0.0f) return;
            const float disc = b * b - cc;
            if (disc < 0.0f) return;
            const float t = std::max(0.0f, -b - std::sqrt(disc));
            const std::int64_t id = particles_.ids.id_of(r);
            if (t > best || (t == best && hit.particle >= 0 && id > hit.particle)) return;  // ties: lower id
            best = t;
            hit.particle = id;
            hit.distance = t;
            hit.point = o + t * d;
            hit.normal = direction_or_fallback<D>(Vec<D>(m + t * d));
          });
          int axis = 0;
          for (int a = 1; a < D; ++a)
            if (next[a] < next[axis]) axis = a;
          const float exit = next[axis];
          if ((hit.particle >= 0 && best <= exit) || exit > leave) break;
          c[axis] += step[axis];
          next[axis] += delta[axis];
          if (c[axis] < -1 || c[axis] > grid.dims[axis]) break;
        }
      }
    }
    // Colliders: sphere tracing along the ray inside each one's bounds (an SDF never
    // overestimates the distance to its surface, so a step of that length never passes it).
    for (std::size_t ci = 0; ci < colliders_.size(); ++ci) {
      const Collider<D>& c = colliders_[ci];
      auto [enter, leave] = slab<D>(o, d, c.bounds_min, c.bounds_max);
      float t = std::max(enter, 0.0f);
      leave = std::min(leave, best);
      for (int i = 0; i < kMaxTraceSteps && t <= leave; ++i) {
        const Vec<D> at = o + t * d;
        const float gap = distance<D>(c, at);
        if (gap <= 1e-5f * (1.0f + t)) {
          if (t < best || (t == best && hit.particle < 0 && hit.collider < 0)) {
            best = t;
            hit.particle = -1;
            hit.collider = static_cast<std::int64_t>(ci);
            hit.distance = t;
            hit.point = at;
            hit.normal = gradient<D>(c, at);
          }
          break;
        }
        t += gap;
      }
    }
  }, Work::Heavy);
  return hits;
}

#define VERLETPP_INSTANTIATE(D)                                                                                \
  template QueryHits World<D>::query_point(const float*, std::size_t, QueryFilter) const;                      \
  template QueryHits World<D>::query_radius(const float*, std::size_t, float, QueryFilter) const;              \
  template QueryHits World<D>::query_box(const float*, const float*, std::size_t, QueryFilter) const;          \
  template void World<D>::nearest(const float*, std::size_t, int, std::int64_t*, float*, QueryFilter) const;   \
  template std::vector<RayHit<D>> World<D>::raycast(const float*, const float*, std::size_t, float, QueryFilter) const;
VERLETPP_INSTANTIATE(2)
VERLETPP_INSTANTIATE(3)
#undef VERLETPP_INSTANTIATE

}  // namespace verletpp
