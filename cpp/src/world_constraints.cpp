// Adding constraints, and removing the ones that break.
#include <cmath>

#include "stages.h"
#include "validate.h"
#include "verletpp/world.h"

namespace verletpp {

template <int D>
std::int64_t World<D>::add_distance_constraints(std::size_t count, const std::int64_t* a, const std::int64_t* b,
                                                const float* rest_lengths, const float* compliances,
                                                const float* break_strains) {
  std::vector<std::int32_t> rows_a(count), rows_b(count);
  for (std::size_t k = 0; k < count; ++k) {
    rows_a[k] = static_cast<std::int32_t>(particle_row(a[k], element("a", k).c_str()));
    rows_b[k] = static_cast<std::int32_t>(particle_row(b[k], element("b", k).c_str()));
    require(rows_a[k] != rows_b[k], "constraint " + std::to_string(k) + " joins particle " + std::to_string(a[k]) + " to itself");
    if (rest_lengths) require_finite_at_least(rest_lengths[k], 0.0f, element("rest_length", k));
    require_finite_at_least(compliances[k], 0.0f, element("compliance", k));
    require_finite_at_least(break_strains[k], 0.0f, element("break_strain", k));
  }
  DistanceConstraints& c = distance_;
  for (std::size_t k = 0; k < count; ++k) {
    c.a.push_back(rows_a[k]);
    c.b.push_back(rows_b[k]);
    c.rest_length.push_back(rest_lengths ? rest_lengths[k]
                                         : (row<D>(particles_.position.data(), rows_a[k]) -
                                            row<D>(particles_.position.data(), rows_b[k])).norm());
    c.compliance.push_back(compliances[k]);
    c.break_strain.push_back(break_strains[k]);
  }
  c.lambda.resize(c.size(), 0.0f);
  c.order_dirty = true;
  return c.ids.append(count);
}

template <int D> void World<D>::remove_constraint_rows(const std::vector<bool>& keep) {
  DistanceConstraints& c = distance_;
  const std::vector<std::int64_t> remap = c.ids.compact(keep);
  compact_rows(c.a, remap);
  compact_rows(c.b, remap);
  compact_rows(c.rest_length, remap);
  compact_rows(c.compliance, remap);
  compact_rows(c.break_strain, remap);
  compact_rows(c.lambda, remap);
  c.order_dirty = true;
}

template <int D> void World<D>::remove_broken_constraints() {
  const std::vector<std::pair<std::int64_t, float>> broken = strained_past_breaking<D>(particles_, distance_);
  if (broken.empty()) return;
  std::vector<bool> keep(distance_.size(), true);
  for (const auto& [k, strain] : broken) {
    broken_.push_back(BrokenConstraint{distance_.ids.id_of(static_cast<std::size_t>(k)), strain});
    keep[static_cast<std::size_t>(k)] = false;
  }
  remove_constraint_rows(keep);
}

#define VERLETPP_INSTANTIATE(D)                                                                                   \
  template std::int64_t World<D>::add_distance_constraints(std::size_t, const std::int64_t*, const std::int64_t*, \
                                                           const float*, const float*, const float*);             \
  template void World<D>::remove_constraint_rows(const std::vector<bool>&);                                       \
  template void World<D>::remove_broken_constraints();
VERLETPP_INSTANTIATE(2)
VERLETPP_INSTANTIATE(3)
#undef VERLETPP_INSTANTIATE

}  // namespace verletpp
