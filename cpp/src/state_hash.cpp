// state_hash(): the determinism check. Bit patterns, not values, so -0.0 != 0.0 and any
// difference in rounding shows.
#include "fnv1a.h"
#include "verletpp/world.h"

namespace verletpp {

template <int D> std::uint64_t World<D>::state_hash() const {
  std::uint64_t hash = kFnv1aBasis;
  auto add = [&](const auto& values) { fnv1a(hash, values.data(), values.size() * sizeof(values[0])); };
  add(particles_.position);
  add(particles_.displacement);  // the previous position is x - displacement
  add(particles_.slow_time);
  add(particles_.asleep);
  return hash;
}

template std::uint64_t World<2>::state_hash() const;
template std::uint64_t World<3>::state_hash() const;

}  // namespace verletpp
