// Sleeping: islands at rest stop moving and cost next to nothing, until something wakes them.
//
// An island is a set of dynamic particles joined by touching contacts (a carried normal
// impulse) and by constraints; kinematic particles join nothing (as static bodies in Box2D).
// After every frame each awake particle's slow_time grows while it is slower than
// sleep_speed, and an island whose every particle has been slow for sleep_time falls asleep:
// its displacements become zero. During a frame a sleeping particle is kinematic (inverse
// mass 0, displacement 0), so every stage leaves it where it is, and the contact solve skips
// its pairs with other sleepers; their carried impulses stay in the list, so a woken pile
// does not sag. At the start of a frame an island wakes when a moving particle (awake, or
// kinematic with a displacement) touches or closes on one of its particles within the frame,
// and every island wakes when a sleeping particle's position or displacement was written
// (a checksum), or the API changed the world (velocities, constraints, pins, filters,
// colliders, settings, removal). The islands are found serially in list order, so the
// thread count changes nothing.
#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <stdexcept>
#include <string>

#include "contact_solver.h"
#include "fnv1a.h"
#include "validate.h"
#include "verletpp/world.h"

namespace verletpp {
namespace {

struct UnionFind {
  std::vector<std::uint32_t> parent;
  explicit UnionFind(std::size_t n) : parent(n) {
    for (std::size_t i = 0; i < n; ++i) parent[i] = static_cast<std::uint32_t>(i);
  }
  std::uint32_t find(std::uint32_t i) {
    while (parent[i] != i) i = parent[i] = parent[parent[i]];
    return i;
  }
  void join(std::uint32_t a, std::uint32_t b) {
    a = find(a), b = find(b);
    if (a != b) parent[std::max(a, b)] = std::min(a, b);
  }
};

}  // namespace

template <int D> void World<D>::wake_all() {
  contacts_.keepable = false;  // every edit wakes all, and its pairs' materials or filters may be the old world's
  std::fill(particles_.asleep.begin(), particles_.asleep.end(), 0);
  std::fill(particles_.slow_time.begin(), particles_.slow_time.end(), 0.0f);
  sleepers_ = 0;
}

template <int D> std::uint64_t World<D>::sleepers_checksum() const {
  Fnv1aChains hash;
  for (std::size_t i = 0; i < particles_.size(); ++i)
    if (particles_.asleep[i]) {
      float words[2 * D];
      std::memcpy(words, &particles_.position[i * D], D * sizeof(float));
      std::memcpy(words + D, &particles_.displacement[i * D], D * sizeof(float));
      hash.words<2 * D>(words);
    }
  return hash.value();
}

template <int D> bool World<D>::frozen() const {
  if (sleepers_ == 0) return false;
  for (std::size_t i = 0; i < particles_.size(); ++i) {
    if (particles_.asleep[i]) continue;
    if (particles_.inverse_mass[i] > 0.0f) return false;  // an awake dynamic particle
    for (int k = 0; k < D; ++k)
      if (particles_.displacement[i * D + k] != 0.0f) return false;  // a moving kinematic one
  }
  return true;
}

template <int D> void World<D>::begin_sleep_frame() {
  if (!settings_.sleep) {
    if (sleepers_ > 0) wake_all();
    return;
  }
  if (sleepers_ > 0 && sleepers_checksum() != sleepers_checksum_) wake_all();
}

template <int D> bool World<D>::wake_touched_islands(int substeps) {
  return wake_islands_touched_by(substeps, [&](auto&& pair) {
    for (const PairContact<D>& c : contacts_.pairs) pair(contacts_.rows[c.a], contacts_.rows[c.b], c.reach);
  });
}

template <int D> bool World<D>::wake_touched_by_search(const ContactList<D>& list) {
  const float* radius = particles_.radius.data();
  return wake_islands_touched_by(list.lifetime, [&](auto&& pair) {
    for (const std::vector<std::array<std::uint32_t, 2>>& column : list.scratch)
      for (const std::array<std::uint32_t, 2>& slots : column) {
        // As the pair's entry will have it: lower row first, reach r_a + r_b (make_pair).
        const std::uint32_t a = std::min(list.rows[slots[0]], list.rows[slots[1]]);
        const std::uint32_t b = std::max(list.rows[slots[0]], list.rows[slots[1]]);
        pair(a, b, radius[a] + radius[b]);
      }
  });
}

template <int D> template <typename EachPair> bool World<D>::wake_islands_touched_by(int substeps, EachPair&& each_pair) {
  if (sleepers_ == 0) return false;
  const Particles<D>& p = particles_;
  std::vector<std::uint8_t> wake(p.size(), 0);  // by island root
  bool any = false;
  auto moving = [&](std::size_t i) {
    if (p.asleep[i]) return false;
    if (p.inverse_mass[i] > 0.0f) return true;
    return row<D>(p.displacement.data(), i).squaredNorm() > 0.0f;
  };
  each_pair([&](std::size_t a, std::size_t b, float reach) {
    if (p.asleep[a] == p.asleep[b]) return;
    const std::size_t sleeper = p.asleep[a] ? a : b, mover = p.asleep[a] ? b : a;
    if (!moving(mover)) return;
    const Vec<D> delta = row<D>(p.position.data(), a) - row<D>(p.position.data(), b);
    const float distance = delta.norm();
    const float gap = distance - reach;
    const float closing = distance > 0.0f
        ? (row<D>(p.displacement.data(), a) - row<D>(p.displacement.data(), b)).dot(delta / distance) : -1.0f;
    if (gap + static_cast<float>(substeps) * std::min(closing, 0.0f) < 0.0f) {
      wake[island_[sleeper]] = 1;
      any = true;
    }
  });
  if (!any) return false;
  for (std::size_t i = 0; i < p.size(); ++i)
    if (p.asleep[i] && wake[island_[i]]) {
      particles_.asleep[i] = 0;
      particles_.slow_time[i] = 0.0f;
      --sleepers_;
    }
  return true;
}

template <int D> void World<D>::hold_sleepers() {
  release_sleepers();
  if (sleepers_ == 0) return;
  for (std::size_t i = 0; i < particles_.size(); ++i)
    if (particles_.asleep[i]) {
      stashed_inverse_mass_.emplace_back(static_cast<std::uint32_t>(i), particles_.inverse_mass[i]);
      particles_.inverse_mass[i] = 0.0f;
    }
  // The contact passes read inverse masses in slot order.
  if (!contacts_.identity_order)
    for (std::size_t k = 0; k < contacts_.rows.size() && k < sorted_.inverse_mass.size(); ++k)
      if (particles_.asleep[contacts_.rows[k]]) sorted_.inverse_mass[k] = 0.0f;
  keep_awake_first<D>(contacts_, contacts_.identity_order ? particles_.inverse_mass.data() : sorted_.inverse_mass.data(),
                      particles_.asleep.data());
}

template <int D> void World<D>::release_sleepers() {
  for (const auto& [i, w] : stashed_inverse_mass_) particles_.inverse_mass[i] = w;
  stashed_inverse_mass_.clear();
}

// Each island's root is its lowest row whatever the order of the joins, so a world restored
// from a file finds the same islands as the one that saved it.
template <int D> void World<D>::compute_islands() {
  const Particles<D>& p = particles_;
  const std::size_t n = p.size();
  UnionFind islands(n);
  auto dynamic = [&](std::size_t i) { return p.inverse_mass[i] > 0.0f; };
  auto join = [&](std::size_t a, std::size_t b) {
    if (dynamic(a) && dynamic(b)) islands.join(static_cast<std::uint32_t>(a), static_cast<std::uint32_t>(b));
  };
  for (const PairContact<D>& c : contacts_.pairs)
    if (c.normal_impulse > 0.0f) join(contacts_.rows[c.a], contacts_.rows[c.b]);
  const Constraints<D>& k = constraints_;
  for (std::size_t r = 0; r < k.distance.size(); ++r) join(k.distance.a[r], k.distance.b[r]);
  for (std::size_t r = 0; r < k.long_range.size(); ++r) join(k.long_range.anchor[r], k.long_range.particle[r]);
  for (std::size_t r = 0; r < k.angles.size(); ++r) join(k.angles.a[r], k.angles.b[r]), join(k.angles.b[r], k.angles.c[r]);
  for (std::size_t g = 0; g < k.shapes.size(); ++g)
    for (std::int32_t m = k.shapes.member_begin[g] + 1; m < k.shapes.member_begin[g + 1]; ++m)
      join(k.shapes.members[k.shapes.member_begin[g]], k.shapes.members[m]);
  for (std::size_t v = 0; v < k.volumes.size(); ++v)
    for (std::int32_t m = k.volumes.member_begin[v] + 1; m < k.volumes.member_begin[v + 1]; ++m)
      join(k.volumes.members[k.volumes.member_begin[v]], k.volumes.members[m]);
  island_.resize(n);
  for (std::size_t i = 0; i < n; ++i) island_[i] = islands.find(static_cast<std::uint32_t>(i));
}

template <int D>
void World<D>::set_sleep_state(const std::int64_t* ids, std::size_t count, const std::uint8_t* asleep,
                               const float* slow_time) {
  std::vector<std::size_t> rows(count);
  for (std::size_t k = 0; k < count; ++k) {
    rows[k] = particle_row(ids[k], "ids", k);
    if (!std::isfinite(slow_time[k]) || slow_time[k] < 0.0f)
      throw std::invalid_argument(element("slow_time", k) + " must be finite and >= 0, got " + std::to_string(slow_time[k]));
    if (asleep[k] && particles_.inverse_mass[rows[k]] <= 0.0f)
      throw std::invalid_argument(element("asleep", k) + ": a kinematic particle cannot sleep");
  }
  for (std::size_t k = 0; k < count; ++k) {
    particles_.asleep[rows[k]] = asleep[k] ? 1 : 0;
    particles_.slow_time[rows[k]] = slow_time[k];
    if (asleep[k])
      for (int c = 0; c < D; ++c) particles_.displacement[rows[k] * D + c] = 0.0f;
  }
  sleepers_ = 0;
  for (std::uint8_t a : particles_.asleep) sleepers_ += a;
  compute_islands();
  sleepers_checksum_ = sleepers_checksum();
}

template <int D> void World<D>::end_sleep_frame(float dt) {
  Particles<D>& p = particles_;
  release_sleepers();
  if (!settings_.sleep) return;
  const std::size_t n = p.size();
  const float limit = settings_.sleep_speed * substep_dt_;
  // An island falls asleep once its every particle has been slow for sleep_time: while no
  // particle has (a pour, anything moving) and none sleeps, no island can, and the islands
  // are not needed (they cost a union-find over the list, on one thread).
  bool rested_any = sleepers_ > 0;
  for (std::size_t i = 0; i < n; ++i) {
    if (p.asleep[i] || p.inverse_mass[i] <= 0.0f) continue;
    const bool slow = row<D>(p.displacement.data(), i).squaredNorm() < limit * limit;
    p.slow_time[i] = slow ? p.slow_time[i] + dt : 0.0f;
    rested_any = rested_any || p.slow_time[i] >= settings_.sleep_time;
  }
  if (!rested_any) {
    island_.clear();  // wake_islands_touched_by reads them only with sleepers
    sleepers_checksum_ = sleepers_checksum();
    return;
  }
  compute_islands();
  std::vector<float> rested(n, INFINITY);
  auto dynamic = [&](std::size_t i) { return p.inverse_mass[i] > 0.0f; };
  for (std::size_t i = 0; i < n; ++i)
    if (dynamic(i)) rested[island_[i]] = std::min(rested[island_[i]], p.slow_time[i]);
  sleepers_ = 0;
  for (std::size_t i = 0; i < n; ++i) {
    if (!dynamic(i)) continue;
    p.asleep[i] = rested[island_[i]] >= settings_.sleep_time;
    if (p.asleep[i]) {
      for (int c = 0; c < D; ++c) p.displacement[i * D + c] = 0.0f;
      ++sleepers_;
    }
  }
  sleepers_checksum_ = sleepers_checksum();
}

#define VERLETPP_INSTANTIATE(D)                                  \
  template void World<D>::wake_all();                            \
  template std::uint64_t World<D>::sleepers_checksum() const;    \
  template bool World<D>::frozen() const;                        \
  template void World<D>::begin_sleep_frame();                   \
  template bool World<D>::wake_touched_islands(int);             \
  template bool World<D>::wake_touched_by_search(const ContactList<D>&); \
  template void World<D>::hold_sleepers();                       \
  template void World<D>::release_sleepers();                    \
  template void World<D>::end_sleep_frame(float);                \
  template void World<D>::compute_islands();                     \
  template void World<D>::set_sleep_state(const std::int64_t*, std::size_t, const std::uint8_t*, const float*);
VERLETPP_INSTANTIATE(2)
VERLETPP_INSTANTIATE(3)
#undef VERLETPP_INSTANTIATE

}  // namespace verletpp
