// state_hash(): the determinism check. Bit patterns, not values, so -0.0 != 0.0 and any
// difference in rounding shows.
#include <cstring>

#include "verletpp/world.h"

namespace verletpp {
namespace {

void fnv1a(std::uint64_t& hash, const std::vector<float>& values) {
  for (float v : values) {
    std::uint32_t bits;
    std::memcpy(&bits, &v, sizeof bits);
    for (int byte = 0; byte < 4; ++byte) {
      hash ^= (bits >> (8 * byte)) & 0xFFu;
      hash *= 0x100000001B3ull;
    }
  }
}

}  // namespace

template <int D> std::uint64_t World<D>::state_hash() const {
  std::uint64_t hash = 0xCBF29CE484222325ull;
  fnv1a(hash, particles_.position);
  fnv1a(hash, particles_.displacement);  // the previous position is x - displacement
  fnv1a(hash, particles_.slow_time);
  for (std::uint8_t a : particles_.asleep) hash = (hash ^ a) * 0x100000001B3ull;
  return hash;
}

template std::uint64_t World<2>::state_hash() const;
template std::uint64_t World<3>::state_hash() const;

}  // namespace verletpp
