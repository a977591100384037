// Stage 2: particle-particle contacts, Gauss-Seidel over the grid in coloured columns.
//
// Why it is deterministic and converges: each x column of cells only touches itself and
// the next column (forward neighbours), so all even columns can be solved at once, then
// all odd ones. Inside a column, pairs are solved one after the other (Gauss-Seidel) in
// slot order, which is fixed by the data. No two threads ever touch the same particle and
// the order inside a column does not depend on who runs it, so any thread count gives the
// same bits. Each pass is a sequence of exact projections onto non-overlap, which is
// the convergent PBD/Gauss-Seidel scheme; substeps supply the repeated passes.
#include <cmath>

#include "contact.h"
#include "neighbour_ranges.h"
#include "parallel.h"
#include "stages.h"

namespace verletpp {
namespace {

/// The arrays a pair kernel reads. Motion (x, d) and what every candidate test and push
/// needs (radius, w) are indexed by slot: the world's rows (brute force) or the sorted copy.
/// The filter and material arrays are only read for overlapping pairs and stay indexed by
/// row in the world's arrays, so the sorted copy does not carry them.
template <int D> struct PairArrays {
  float* x;
  float* d;
  const float* radius;
  const float* w;
  const std::uint32_t* material;        // by row
  const std::uint32_t* group;           // by row
  const std::uint32_t* mask;            // by row
  const std::uint8_t* has_exclusions;   // by row
};

template <int D> PairArrays<D> arrays_of(Particles<D>& p) {
  return {p.position.data(), p.displacement.data(), p.radius.data(), p.inverse_mass.data(),
          p.material.data(), p.collision_group.data(), p.collision_mask.data(), p.has_exclusions.data()};
}

template <int D> PairArrays<D> arrays_of(SortedParticles<D>& s, const Particles<D>& p) {
  return {s.position.data(), s.displacement.data(), s.radius.data(), s.inverse_mass.data(),
          p.material.data(), p.collision_group.data(), p.collision_mask.data(), p.has_exclusions.data()};
}

/// True when slots i and j overlap: the cheap test every candidate pair gets.
template <int D> inline bool overlapping(const PairArrays<D>& a, std::size_t i, std::size_t j) {
  const float reach = a.radius[i] + a.radius[j];
  return (row<D>(a.x, i) - row<D>(a.x, j)).squaredNorm() < reach * reach;
}

/// True when overlapping slots i, j (rows ri, rj) may collide: filter bits, not an
/// excluded pair, at least one dynamic.
template <int D>
inline bool may_collide(const PairArrays<D>& a, std::size_t i, std::size_t j, std::uint64_t ri, std::uint64_t rj,
                        const ContactContext& context) {
  if (!((a.group[ri] & a.mask[rj]) && (a.group[rj] & a.mask[ri]) && a.w[i] + a.w[j] > 0.0f)) return false;
  return !(a.has_exclusions[ri] && a.has_exclusions[rj] && context.is_excluded(ri, rj));
}

/// Resolves overlapping slots i, j (rows ri < rj, so the arithmetic is the same whichever
/// loop found the pair). Returns true when the pair was in contact.
template <int D>
inline bool resolve_overlap(const PairArrays<D>& a, std::size_t i, std::size_t j, std::uint64_t ri,
                            std::uint64_t rj, const ContactContext& context) {
  if (ri > rj) {
    std::swap(i, j);
    std::swap(ri, rj);
  }
  if (!may_collide(a, i, j, ri, rj, context)) return false;
  auto xi = row<D>(a.x, i);
  auto xj = row<D>(a.x, j);
  const Vec<D> delta = xi - xj;
  const float distance = delta.norm();
  const Vec<D> n = distance > 0.0f ? Vec<D>(delta / distance) : coincident_direction<D>(ri, rj);
  const float depth = a.radius[i] + a.radius[j] - distance;
  const float total = a.w[i] + a.w[j];
  auto di = row<D>(a.d, i);
  auto dj = row<D>(a.d, j);
  const ContactResponse<D> r = contact_response<D>(Vec<D>(di - dj), n, depth,
                                                   context.pair(a.material[ri], a.material[rj]),
                                                   context.restitution_threshold, context.push_limit);
  apply_pair_response<D>(r, a.w[i] / total, a.w[j] / total, xi, di, xj, dj);
  return true;
}

/// Visits every forward pair (i, j) of one x column of cells, i before j in slot order.
template <int D, typename Visit>
inline void for_each_pair_in_column(const Grid<D>& grid, std::int64_t column, Visit&& visit) {
  for_each_cell_in_column<D>(grid, column, [&](std::int64_t cell, const ForwardNeighbours<D>& ranges) {
    const std::uint32_t end = grid.cell_begin[cell + 1];
    for (std::uint32_t i = grid.cell_begin[cell]; i < end; ++i) {
      for (std::uint32_t j = i + 1; j < ranges.range[0].end; ++j) visit(i, j);
      for (int r = 1; r < ranges.count; ++r)
        for (std::uint32_t j = ranges.range[r].begin; j < ranges.range[r].end; ++j) visit(i, j);
    }
  });
}

template <int D> void gather(const Particles<D>& p, const Grid<D>& grid, SortedParticles<D>& s, int threads) {
  const std::int64_t n = static_cast<std::int64_t>(p.size());
  s.position.resize(n * D);
  s.displacement.resize(n * D);
  s.radius.resize(n);
  s.inverse_mass.resize(n);
  parallel_for(n, threads, [&](std::int64_t k) {
    const std::size_t i = grid.sorted[k];
    row<D>(s.position.data(), k) = row<D>(p.position.data(), i);
    row<D>(s.displacement.data(), k) = row<D>(p.displacement.data(), i);
    s.radius[k] = p.radius[i];
    s.inverse_mass[k] = p.inverse_mass[i];
  });
}

template <int D> void scatter(Particles<D>& p, const Grid<D>& grid, const SortedParticles<D>& s, int threads) {
  const std::int64_t n = static_cast<std::int64_t>(p.size());
  parallel_for(n, threads, [&](std::int64_t k) {
    const std::size_t i = grid.sorted[k];
    row<D>(p.position.data(), i) = row<D>(s.position.data(), k);
    row<D>(p.displacement.data(), i) = row<D>(s.displacement.data(), k);
  });
}

}  // namespace

template <int D>
std::int64_t collide_particles_grid(Particles<D>& particles, const Grid<D>& grid, SortedParticles<D>& sorted,
                                    const ContactContext& context, int threads) {
  gather(particles, grid, sorted, threads);
  const PairArrays<D> a = arrays_of(sorted, particles);
  const std::uint32_t* rows = grid.sorted.data();
  const std::int64_t columns = grid.dims[0];
  // Columns of one parity never share a particle; few particles means one thread anyway.
  const int nt = particles.size() < min_parallel_items(Work::Heavy) ? 1 : threads;
  std::int64_t contacts = 0;
  for (int parity = 0; parity < 2; ++parity) {
    contacts += parallel_count((columns - parity + 1) / 2, nt, [&](std::int64_t k) {
      std::int64_t found = 0;
      for_each_pair_in_column<D>(grid, parity + 2 * k, [&](std::uint32_t i, std::uint32_t j) {
        if (overlapping(a, i, j)) found += resolve_overlap<D>(a, i, j, rows[i], rows[j], context);
      });
      return found;
    }, /*min_items=*/2);
  }
  scatter(particles, grid, sorted, threads);
  return contacts;
}

template <int D>
std::int64_t collide_particles_brute_force(Particles<D>& particles, const ContactContext& context) {
  const PairArrays<D> a = arrays_of(particles);
  const std::size_t n = particles.size();
  std::int64_t contacts = 0;
  for (std::size_t i = 0; i < n; ++i)
    for (std::size_t j = i + 1; j < n; ++j)
      if (overlapping(a, i, j)) contacts += resolve_overlap<D>(a, i, j, i, j, context);
  return contacts;
}

template <int D>
std::vector<std::pair<std::int64_t, std::int64_t>> find_contacts_grid(const Particles<D>& particles,
                                                                      const Grid<D>& grid, const ContactContext& context) {
  // The kernels take mutable arrays; this path only reads them.
  PairArrays<D> a = arrays_of(const_cast<Particles<D>&>(particles));
  std::vector<std::pair<std::int64_t, std::int64_t>> pairs;
  for (std::int64_t column = 0; column < grid.dims[0]; ++column) {
    for_each_pair_in_column<D>(grid, column, [&](std::uint32_t i, std::uint32_t j) {
      const std::int64_t ri = grid.sorted[i], rj = grid.sorted[j];
      if (overlapping(a, ri, rj) && may_collide(a, ri, rj, ri, rj, context))
        pairs.emplace_back(std::min(ri, rj), std::max(ri, rj));
    });
  }
  std::sort(pairs.begin(), pairs.end());
  return pairs;
}

template <int D>
std::vector<std::pair<std::int64_t, std::int64_t>> find_contacts_brute_force(const Particles<D>& particles,
                                                                             const ContactContext& context) {
  PairArrays<D> a = arrays_of(const_cast<Particles<D>&>(particles));
  std::vector<std::pair<std::int64_t, std::int64_t>> pairs;
  const std::int64_t n = static_cast<std::int64_t>(particles.size());
  for (std::int64_t i = 0; i < n; ++i)
    for (std::int64_t j = i + 1; j < n; ++j)
      if (overlapping(a, i, j) && may_collide(a, i, j, i, j, context)) pairs.emplace_back(i, j);
  return pairs;
}

#define VERLETPP_INSTANTIATE(D)                                                                              \
  template std::int64_t collide_particles_grid<D>(Particles<D>&, const Grid<D>&, SortedParticles<D>&,       \
                                                  const ContactContext&, int);                               \
  template std::int64_t collide_particles_brute_force<D>(Particles<D>&, const ContactContext&);              \
  template std::vector<std::pair<std::int64_t, std::int64_t>> find_contacts_grid<D>(                         \
      const Particles<D>&, const Grid<D>&, const ContactContext&);                                           \
  template std::vector<std::pair<std::int64_t, std::int64_t>> find_contacts_brute_force<D>(                  \
      const Particles<D>&, const ContactContext&);
VERLETPP_INSTANTIATE(2)
VERLETPP_INSTANTIATE(3)
#undef VERLETPP_INSTANTIATE

}  // namespace verletpp
