#pragma once
// The four stages of a substep, each a plain function over the world's arrays.
#include <algorithm>
#include <cstdint>
#include <utility>
#include <vector>

#include "verletpp/broadphase_grid.h"
#include "verletpp/colliders.h"
#include "verletpp/constraints.h"
#include "verletpp/material.h"
#include "verletpp/particles.h"

namespace verletpp {

/// Material pair table and restitution threshold, as the contact loops need them.
struct ContactContext {
  const ContactMaterial* table = nullptr;
  std::uint32_t material_count = 1;
  float restitution_threshold = 0.0f;  // displacement units: speed * h
  float push_limit = 0.0f;             // displacement units: max_push_speed * h
  const std::uint64_t* excluded = nullptr;  // sorted (min id << 32 | max id)
  std::size_t excluded_count = 0;
  const std::int32_t* id_of_row = nullptr;

  /// True when rows ra, rb (both flagged has_exclusions) form an excluded pair.
  bool is_excluded(std::uint64_t ra, std::uint64_t rb) const {
    std::uint64_t a = static_cast<std::uint64_t>(id_of_row[ra]), b = static_cast<std::uint64_t>(id_of_row[rb]);
    if (a > b) std::swap(a, b);
    const std::uint64_t key = (a << 32) | b;
    const std::uint64_t* end = excluded + excluded_count;
    const std::uint64_t* at = std::lower_bound(excluded, end, key);
    return at != end && *at == key;
  }
  const ContactMaterial& pair(std::uint32_t a, std::uint32_t b) const {
    return table[a * material_count + b];
  }
  /// Rows ra and rb's (a world of one material reads no row).
  template <typename Particles>
  const ContactMaterial& pair(const Particles& p, std::uint64_t ra, std::uint64_t rb) const {
    return material_count == 1 ? table[0] : pair(p.material[ra], p.material[rb]);
  }
};

/// True when rows ra, rb may collide: filter bits, not an excluded pair, at least one dynamic.
template <int D>
inline bool may_collide(const Particles<D>& p, std::uint64_t ra, std::uint64_t rb, const ContactContext& context) {
  if (!((p.collision_group[ra] & p.collision_mask[rb]) && (p.collision_group[rb] & p.collision_mask[ra]) &&
        p.inverse_mass[ra] + p.inverse_mass[rb] > 0.0f))
    return false;
  return !(p.has_exclusions[ra] && p.has_exclusions[rb] && context.is_excluded(ra, rb));
}

template <int D> struct OutrunCheck;

/// Stage 1: d = damping * d + g h^2; x += d for dynamic particles, x += d for kinematic ones,
/// over `count` particles in either order (rows, or the contact list's slots). Returns how
/// many dynamic particles now move further than their radius in a substep (the particle
/// sweep's candidates), counted on the way. With `check` (slot order), it also runs the
/// contact-list patch's check on the new positions (outrun_check.h). `moving_fours`
/// (optional, ContactList::awake_fours) flags the fours of particles k..k + 3 with one
/// awake: the others are sleepers held still, which it passes over.
template <int D>
std::int64_t integrate(float* x, float* d, const float* inverse_mass, const float* radius, std::int64_t count,
                       const Vec<D>& gravity_h2, float damping_factor, int threads,
                       const OutrunCheck<D>* check = nullptr, const std::uint8_t* moving_fours = nullptr);

/// Stage 1b: continuous collision between particles (sweep_particles.cpp). Each dynamic
/// particle that moved further than its radius this substep (every one when `all`, else
/// those flagged bullet) is put back where its path first touches another particle, and the
/// two share their approach. `fast` is integrate's count (none: nothing to scan). Returns
/// how many hit.
template <int D>
std::int64_t sweep_fast_particles(Particles<D>& particles, std::int64_t fast, const ContactContext& context,
                                  float max_radius, bool all, int threads);

/// Stage 2 (particle pairs) is declared in contact_solver.h.

/// Overlapping pairs (rows, a < b) without solving.
template <int D>
std::vector<std::pair<std::int64_t, std::int64_t>> find_contacts_grid(const Particles<D>& particles,
                                                                      const Grid<D>& grid, const ContactContext& context);
template <int D>
std::vector<std::pair<std::int64_t, std::int64_t>> find_contacts_brute_force(const Particles<D>& particles,
                                                                             const ContactContext& context);

/// Stage 3: `iterations` passes over every constraint type (XPBD and shape matching). Each
/// pass also pushes shape-group members out of the colliders (see solve_constraints.cpp).
template <int D>
void solve_constraints(Particles<D>& particles, Constraints<D>& constraints, const std::vector<Collider<D>>& colliders,
                       const ContactContext& context, float h, int iterations, int threads);

/// Pushes the given rows out of every collider they touch, serially (stage 3 uses it for
/// shape-group members; everything else meets the colliders in the contact solve).
template <int D>
void collide_rows_with_colliders(Particles<D>& particles, const std::vector<std::int32_t>& rows,
                                 const std::vector<Collider<D>>& colliders, const ContactContext& context);

}  // namespace verletpp
