// Collision exclusions: particle pairs that never collide, whatever their filter bits say.
// The user's own (exclude_collisions) and each shape group's touching members are kept
// apart, so that releasing one never frees the other's; the contact loops read their union.
#include <algorithm>

#include "verletpp/world.h"

namespace verletpp {

template <int D> void World<D>::exclude_collisions(const std::int64_t* a, const std::int64_t* b, std::size_t count) {
  std::vector<std::size_t> ra(count), rb(count);
  for (std::size_t k = 0; k < count; ++k) {
    ra[k] = particle_row(a[k], "a", k);
    rb[k] = particle_row(b[k], "b", k);
  }
  for (std::size_t k = 0; k < count; ++k) {
    user_excluded_.push_back(pair_key(a[k], b[k]));
    particles_.has_exclusions[ra[k]] = 1;
    particles_.has_exclusions[rb[k]] = 1;
  }
  std::sort(user_excluded_.begin(), user_excluded_.end());
  user_excluded_.erase(std::unique(user_excluded_.begin(), user_excluded_.end()), user_excluded_.end());
  rebuild_excluded();
  wake_all();  // an edit may move what sleeps
}

// Only the user's own exclusions: a pair a shape group excludes stays excluded while the
// group exists (releasing the group frees it).
template <int D> void World<D>::include_collisions(const std::int64_t* a, const std::int64_t* b, std::size_t count) {
  for (std::size_t k = 0; k < count; ++k) {
    particle_row(a[k], "a", k);
    particle_row(b[k], "b", k);
  }
  std::vector<std::uint64_t> drop(count);
  for (std::size_t k = 0; k < count; ++k) drop[k] = pair_key(a[k], b[k]);
  std::sort(drop.begin(), drop.end());
  // has_exclusions stays set: a flagged particle without pairs only searches the list in vain.
  user_excluded_.erase(std::remove_if(user_excluded_.begin(), user_excluded_.end(),
                                      [&](std::uint64_t key) { return std::binary_search(drop.begin(), drop.end(), key); }),
                       user_excluded_.end());
  rebuild_excluded();
  wake_all();  // an edit may move what sleeps
}

template <int D> void World<D>::rebuild_excluded() {
  contacts_.keepable = false;  // its pairs were filtered by the old exclusions
  const std::vector<std::uint64_t>& groups = constraints_.shapes.exclusions;
  excluded_.assign(user_excluded_.begin(), user_excluded_.end());
  excluded_.insert(excluded_.end(), groups.begin(), groups.end());
  std::sort(excluded_.begin(), excluded_.end());
  excluded_.erase(std::unique(excluded_.begin(), excluded_.end()), excluded_.end());
}

#define VERLETPP_INSTANTIATE(D)                                                                      \
  template void World<D>::exclude_collisions(const std::int64_t*, const std::int64_t*, std::size_t); \
  template void World<D>::include_collisions(const std::int64_t*, const std::int64_t*, std::size_t); \
  template void World<D>::rebuild_excluded();
VERLETPP_INSTANTIATE(2)
VERLETPP_INSTANTIATE(3)
#undef VERLETPP_INSTANTIATE

}  // namespace verletpp
