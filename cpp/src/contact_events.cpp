// Contact events: what touches at the end of a frame, and what began or ended touching.
#include <algorithm>

#include "stages.h"
#include "verletpp/world.h"

namespace verletpp {
namespace {

using Pairs = std::vector<std::int64_t>;  // 2 entries per pair

// The pairs of `now` missing from `before` (both sorted lexicographically, 2 per pair).
Pairs missing_from(const Pairs& now, const Pairs& before) {
  Pairs out;
  std::size_t j = 0;
  for (std::size_t i = 0; i < now.size(); i += 2) {
    while (j < before.size() && (before[j] < now[i] || (before[j] == now[i] && before[j + 1] < now[i + 1]))) j += 2;
    if (j < before.size() && before[j] == now[i] && before[j + 1] == now[i + 1]) continue;
    out.push_back(now[i]);
    out.push_back(now[i + 1]);
  }
  return out;
}

}  // namespace

template <int D> void World<D>::update_contact_events() {
  ContactEvents<D> e;
  const Particles<D>& p = particles_;
  const float* x = p.position.data();
  // Ids ascend with rows (removal keeps the order), so the sorted row pairs of
  // find_contacts are sorted id pairs, and particle-collider pairs come out sorted too.
  for (const auto& [first, second] : find_contacts(Broadphase::Grid)) {
    const Vec<D> delta = row<D>(x, first) - row<D>(x, second);
    const float distance = delta.norm();
    const Vec<D> n = distance > 0.0f ? Vec<D>(delta / distance) : fallback_normal<D>();
    const float depth = p.radius[first] + p.radius[second] - distance;
    const Vec<D> point = row<D>(x, second) + n * (p.radius[second] - 0.5f * depth);
    e.pairs.insert(e.pairs.end(), {p.ids.id_of(first), p.ids.id_of(second)});
    e.points.insert(e.points.end(), point.data(), point.data() + D);
    e.normals.insert(e.normals.end(), n.data(), n.data() + D);
    e.depths.push_back(depth);
  }
  for (std::size_t i = 0; i < p.size(); ++i) {
    if (p.inverse_mass[i] <= 0.0f) continue;
    const Vec<D> xi = row<D>(x, i);
    const float r = p.radius[i];
    for (std::size_t k = 0; k < colliders_.size(); ++k) {
      const Collider<D>& c = colliders_[k];
      if (!may_touch<D>(c, xi, r)) continue;
      const float distance = verletpp::distance<D>(c, xi);
      if (distance >= r) continue;
      const Vec<D> n = gradient<D>(c, xi);
      const Vec<D> point = xi - n * distance;
      e.collider_pairs.insert(e.collider_pairs.end(), {p.ids.id_of(i), static_cast<std::int64_t>(k)});
      e.collider_points.insert(e.collider_points.end(), point.data(), point.data() + D);
      e.collider_normals.insert(e.collider_normals.end(), n.data(), n.data() + D);
      e.collider_depths.push_back(r - distance);
    }
  }
  e.began = missing_from(e.pairs, events_.pairs);
  e.ended = missing_from(events_.pairs, e.pairs);
  e.collider_began = missing_from(e.collider_pairs, events_.collider_pairs);
  e.collider_ended = missing_from(events_.collider_pairs, e.collider_pairs);
  events_ = std::move(e);
}

template void World<2>::update_contact_events();
template void World<3>::update_contact_events();

}  // namespace verletpp
