#pragma once
// A grid of the particles as they are at the call, for queries that visit only the cells
// they can reach: the spatial queries (queries.cpp) and continuous collision between
// particles (sweep_particles.cpp).
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>

#include "verletpp/broadphase_grid.h"
#include "verletpp/particles.h"
#include "verletpp/queries.h"

namespace verletpp {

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

  /// Walks the cells along the ray o + t d (d unit), t in [0, max_distance], and calls
  /// hit(row, t) for each particle whose sphere, grown by `grow` (at most a cell less the
  /// largest radius), the ray meets, t where it enters (0 from inside); a particle may come
  /// more than once. hit returns how far anything is still wanted (the best distance so far
  /// for a first hit): the walk ends at the first cell whose exit lies beyond it.
  template <typename Hit> void walk_ray(const Vec<D>& o, const Vec<D>& d, float max_distance, float grow, Hit&& hit) const {
    if (p_.size() == 0) return;
    // Every grown sphere lies inside the grid grown by one cell, and touches only the cells
    // next to the one holding its centre.
    const float cell = grid_.cell_size;
    Vec<D> lo, hi;
    for (int a = 0; a < D; ++a) lo[a] = grid_.origin[a] - cell, hi[a] = grid_.origin[a] + (grid_.dims[a] + 1) * cell;
    auto [enter, leave] = slab<D>(o, d, lo, hi);
    enter = std::max(enter, 0.0f), leave = std::min(leave, max_distance);
    if (enter > leave) return;
    const Vec<D> start = o + enter * d;
    std::array<std::int64_t, D> c = coords(start), step{};
    Vec<D> next, delta;
    for (int a = 0; a < D; ++a) {
      c[a] = std::clamp<std::int64_t>(c[a], -1, grid_.dims[a]);
      step[a] = d[a] > 0.0f ? 1 : -1;
      const float boundary = grid_.origin[a] + (c[a] + (d[a] > 0.0f ? 1 : 0)) * cell;
      next[a] = d[a] != 0.0f ? enter + (boundary - start[a]) / d[a] : std::numeric_limits<float>::infinity();
      delta[a] = d[a] != 0.0f ? cell / std::abs(d[a]) : std::numeric_limits<float>::infinity();
    }
    float wanted = max_distance;
    for (int guard = 0; guard < 1 << 24; ++guard) {
      std::array<std::int64_t, D> a0{}, b0{};
      for (int a = 0; a < D; ++a) a0[a] = c[a] - 1, b0[a] = c[a] + 1;
      each_in_cells(a0, b0, [&](std::uint32_t r) {
        const Vec<D> m = o - row<D>(p_.position.data(), r);
        const float radius = p_.radius[r] + grow;
        const float b = m.dot(d), cc = m.squaredNorm() - radius * radius;
        if (cc > 0.0f && b > 0.0f) return;  // outside and heading away
        const float disc = b * b - cc;
        if (disc < 0.0f) return;
        const float t = std::max(0.0f, -b - std::sqrt(disc));
        if (t <= max_distance) wanted = std::min(wanted, hit(r, t));
      });
      int axis = 0;
      for (int a = 1; a < D; ++a)
        if (next[a] < next[axis]) axis = a;
      const float exit = next[axis];
      if (wanted <= exit || exit > leave) return;
      c[axis] += step[axis];
      next[axis] += delta[axis];
      if (c[axis] < -1 || c[axis] > grid_.dims[axis]) return;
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

}  // namespace verletpp
