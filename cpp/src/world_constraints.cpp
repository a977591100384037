// Adding constraints, and removing the ones that break.
#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "stages.h"
#include "validate.h"
#include "verletpp/world.h"

namespace verletpp {

template <int D>
std::int64_t World<D>::add_distance_constraints(std::size_t count, const std::int64_t* a, const std::int64_t* b,
                                                const float* rest_lengths, const float* compliances,
                                                const float* break_strains, const float* dampings,
                                                const std::uint8_t* tethers, const std::int64_t* path_first,
                                                const std::int64_t* path_last, const float* break_forces) {
  require((path_first == nullptr) == (path_last == nullptr), "path_first and path_last must be given together");
  std::vector<std::int32_t> rows_a(count), rows_b(count);
  for (std::size_t k = 0; k < count; ++k) {
    rows_a[k] = static_cast<std::int32_t>(particle_row(a[k], "a", k));
    rows_b[k] = static_cast<std::int32_t>(particle_row(b[k], "b", k));
    require(rows_a[k] != rows_b[k], "constraint " + std::to_string(k) + " joins particle " + std::to_string(a[k]) + " to itself");
    if (rest_lengths) require_finite_at_least(rest_lengths[k], 0.0f, element("rest_length", k));
    if (rest_lengths) require_coordinate(rest_lengths[k], element("rest_length", k));
    require_compliance(compliances[k], element("compliance", k));
    require_finite_at_least(break_strains[k], 0.0f, element("break_strain", k));
    if (break_forces) require_finite_at_least(break_forces[k], 0.0f, element("break_force", k));
    if (dampings) require_finite_at_least(dampings[k], 0.0f, element("damping", k));
    if (tethers && tethers[k] > 2)
      throw std::invalid_argument(element("tether", k) + " must be 0 (rigid), 1 (rope) or 2 (long-range attachment)");
    if (path_first && path_first[k] >= 0) {
      require(tethers && tethers[k] == 2, element("path", k) + ": only long-range attachments have a path");
      // Ids of this call's own rows count as existing (a scene adds links and attachments at once).
      const IdMap& ids = constraints_.distance.ids;
      auto exists = [&](std::int64_t id) {
        return ids.index_of(id) >= 0 || (id >= ids.issued() && id < ids.issued() + static_cast<std::int64_t>(count));
      };
      require(path_first[k] <= path_last[k] && exists(path_first[k]) && exists(path_last[k]),
              element("path", k) + " must name distance constraint ids first <= last, got " +
                  std::to_string(path_first[k]) + ".." + std::to_string(path_last[k]));
    }
  }
  DistanceConstraints& c = constraints_.distance;
  for (std::size_t k = 0; k < count; ++k) {
    c.a.push_back(rows_a[k]);
    c.b.push_back(rows_b[k]);
    c.rest_length.push_back(rest_lengths ? rest_lengths[k]
                                         : (row<D>(particles_.position.data(), rows_a[k]) -
                                            row<D>(particles_.position.data(), rows_b[k])).norm());
    c.compliance.push_back(compliances[k]);
    c.break_strain.push_back(break_strains[k]);
    c.break_force.push_back(break_forces ? break_forces[k] : 0.0f);
    c.tension.push_back(0.0f);
    c.damping.push_back(dampings ? dampings[k] : 0.0f);
    c.tether.push_back(tethers ? tethers[k] : 0);
    const bool has_path = path_first && path_first[k] >= 0;
    c.path_first.push_back(has_path ? path_first[k] : -1);
    c.path_last.push_back(has_path ? path_last[k] : -1);
  }
  c.solve_order.dirty = true;
  wake_all();  // an edit may move what sleeps
  return c.ids.append(count);
}

// Also drops the long-range attachments whose path loses a link: with present[id] over the
// ids that stay, a prefix sum tells in O(1) per attachment whether its id range is whole.
template <int D> void World<D>::remove_distance_rows(std::vector<bool> keep) {
  DistanceConstraints& c = constraints_.distance;
  if (std::find_if(c.path_first.begin(), c.path_first.end(), [](std::int64_t f) { return f >= 0; }) != c.path_first.end()) {
    const std::size_t issued = static_cast<std::size_t>(c.ids.issued());
    std::vector<std::int64_t> present_before(issued + 1, 0);
    std::vector<bool> present(issued, false);
    for (std::size_t row = 0; row < c.size(); ++row) present[static_cast<std::size_t>(c.ids.id_of(row))] = keep[row];
    for (std::size_t id = 0; id < issued; ++id) present_before[id + 1] = present_before[id] + present[id];
    for (std::size_t row = 0; row < c.size(); ++row) {
      const std::int64_t first = c.path_first[row], last = c.path_last[row];
      if (first >= 0 && present_before[last + 1] - present_before[first] != last - first + 1) keep[row] = false;
    }
  }
  const std::vector<std::int64_t> remap = c.ids.compact(keep);
  compact_rows(c.a, remap);
  compact_rows(c.b, remap);
  compact_rows(c.rest_length, remap);
  compact_rows(c.compliance, remap);
  compact_rows(c.break_strain, remap);
  compact_rows(c.break_force, remap);
  compact_rows(c.tension, remap);
  compact_rows(c.damping, remap);
  compact_rows(c.tether, remap);
  compact_rows(c.path_first, remap);
  compact_rows(c.path_last, remap);
  c.solve_order.dirty = true;
}

template <int D>
std::int64_t World<D>::add_pins(std::size_t count, const std::int64_t* ids, const float* targets, const float* compliances) {
  std::vector<std::int32_t> rows(count);
  for (std::size_t k = 0; k < count; ++k) {
    rows[k] = static_cast<std::int32_t>(particle_row(ids[k], "ids", k));
    for (int c = 0; c < D; ++c) require_coordinate(targets[k * D + c], element("targets", k));
    require_compliance(compliances[k], element("compliance", k));
  }
  Pins<D>& pins = constraints_.pins;
  pins.particle.insert(pins.particle.end(), rows.begin(), rows.end());
  pins.target.insert(pins.target.end(), targets, targets + count * D);
  pins.compliance.insert(pins.compliance.end(), compliances, compliances + count);
  pins.lambda.resize(pins.size(), 0.0f);
  wake_all();  // an edit may move what sleeps
  return pins.ids.append(count);
}

template <int D> void World<D>::set_pin_targets(const std::int64_t* pin_ids, std::size_t count, const float* targets) {
  std::vector<std::int64_t> rows(count);
  for (std::size_t k = 0; k < count; ++k) {
    rows[k] = constraints_.pins.ids.index_of(pin_ids[k]);
    if (rows[k] < 0) throw std::out_of_range(element("pin_ids", k) + ": no pin with id " + std::to_string(pin_ids[k]));
    for (int c = 0; c < D; ++c) require_coordinate(targets[k * D + c], element("targets", k));
  }
  for (std::size_t k = 0; k < count; ++k)
    for (int c = 0; c < D; ++c) constraints_.pins.target[rows[k] * D + c] = targets[k * D + c];
  wake_all();  // an edit may move what sleeps
}

template <int D> void World<D>::remove_pins(const std::int64_t* pin_ids, std::size_t count) {
  remove_pin_rows(keep_all_but(constraints_.pins.ids, pin_ids, count, "pin_ids", "pin"));
  wake_all();  // an edit may move what sleeps
}

template <int D> void World<D>::remove_pin_rows(const std::vector<bool>& keep) {
  Pins<D>& pins = constraints_.pins;
  const std::vector<std::int64_t> remap = pins.ids.compact(keep);
  compact_rows(pins.particle, remap);
  compact_rows(pins.target, remap, D);
  compact_rows(pins.compliance, remap);
  compact_rows(pins.lambda, remap);
}

template <int D> void World<D>::exclude_collisions(const std::int64_t* a, const std::int64_t* b, std::size_t count) {
  std::vector<std::size_t> ra(count), rb(count);
  for (std::size_t k = 0; k < count; ++k) {
    ra[k] = particle_row(a[k], "a", k);
    rb[k] = particle_row(b[k], "b", k);
  }
  for (std::size_t k = 0; k < count; ++k) {
    const std::uint64_t lo = static_cast<std::uint64_t>(std::min(a[k], b[k]));
    const std::uint64_t hi = static_cast<std::uint64_t>(std::max(a[k], b[k]));
    excluded_.push_back((lo << 32) | hi);
    particles_.has_exclusions[ra[k]] = 1;
    particles_.has_exclusions[rb[k]] = 1;
  }
  std::sort(excluded_.begin(), excluded_.end());
  excluded_.erase(std::unique(excluded_.begin(), excluded_.end()), excluded_.end());
  wake_all();  // an edit may move what sleeps
}

template <int D> void World<D>::include_collisions(const std::int64_t* a, const std::int64_t* b, std::size_t count) {
  for (std::size_t k = 0; k < count; ++k) {
    particle_row(a[k], "a", k);
    particle_row(b[k], "b", k);
  }
  std::vector<std::uint64_t> drop(count);
  for (std::size_t k = 0; k < count; ++k) {
    const std::uint64_t lo = static_cast<std::uint64_t>(std::min(a[k], b[k]));
    const std::uint64_t hi = static_cast<std::uint64_t>(std::max(a[k], b[k]));
    drop[k] = (lo << 32) | hi;
  }
  std::sort(drop.begin(), drop.end());
  // has_exclusions stays set: a flagged particle without pairs only searches the list in vain.
  excluded_.erase(std::remove_if(excluded_.begin(), excluded_.end(),
                                 [&](std::uint64_t key) { return std::binary_search(drop.begin(), drop.end(), key); }),
                  excluded_.end());
  wake_all();  // an edit may move what sleeps
}

template <int D> void World<D>::remove_broken_constraints() {
  const std::vector<std::pair<std::int64_t, float>> broken = constraints_to_break<D>(particles_, constraints_.distance);
  if (broken.empty()) return;
  std::vector<bool> keep(constraints_.distance.size(), true);
  for (const auto& [k, strain] : broken) {
    broken_.push_back(BrokenConstraint{constraints_.distance.ids.id_of(static_cast<std::size_t>(k)), strain});
    keep[static_cast<std::size_t>(k)] = false;
  }
  remove_distance_rows(keep);
}

#define VERLETPP_INSTANTIATE(D)                                                                                   \
  template std::int64_t World<D>::add_distance_constraints(std::size_t, const std::int64_t*, const std::int64_t*, \
                                                           const float*, const float*, const float*,              \
                                                           const float*, const std::uint8_t*, const std::int64_t*, \
                                                           const std::int64_t*, const float*);                    \
  template std::int64_t World<D>::add_pins(std::size_t, const std::int64_t*, const float*, const float*);         \
  template void World<D>::set_pin_targets(const std::int64_t*, std::size_t, const float*);                        \
  template void World<D>::remove_pins(const std::int64_t*, std::size_t);                                          \
  template void World<D>::remove_pin_rows(const std::vector<bool>&);                                              \
  template void World<D>::exclude_collisions(const std::int64_t*, const std::int64_t*, std::size_t);              \
  template void World<D>::include_collisions(const std::int64_t*, const std::int64_t*, std::size_t);              \
  template void World<D>::remove_distance_rows(std::vector<bool>);                                              \
  template void World<D>::remove_broken_constraints();
VERLETPP_INSTANTIATE(2)
VERLETPP_INSTANTIATE(3)
#undef VERLETPP_INSTANTIATE

}  // namespace verletpp
