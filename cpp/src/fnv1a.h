#pragma once
// 64-bit FNV-1a over bytes: the state hash and the snapshot checksum; over 32-bit words
// (a quarter of the multiplies), in four chains, where only a change matters: the sleepers'
// checksum.
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <initializer_list>

namespace verletpp {

inline constexpr std::uint64_t kFnv1aBasis = 0xCBF29CE484222325ull;

inline void fnv1a(std::uint64_t& hash, const void* data, std::size_t size) {
  const auto* bytes = static_cast<const std::uint8_t*>(data);
  for (std::size_t k = 0; k < size; ++k) hash = (hash ^ bytes[k]) * 0x100000001B3ull;
}

/// FNV-1a over 32-bit words in four chains, word k of each words() call to chain k % 4,
/// folded together by value(): each chain's multiply waits only for its own last one, so
/// four words go at once. Any one changed word still changes its chain (each step is
/// one-to-one in the word), and so the value. The chains are four named words, not an
/// array: GCC 12 at -O2 packed an array's four into two SSE registers and emulated the
/// 64-bit multiplies with shifts, 7x slower (a resting scene's checksum, 360 particles:
/// 2.5 us against 0.37).
struct Fnv1aChains {
  std::uint64_t chain0 = kFnv1aBasis, chain1 = kFnv1aBasis, chain2 = kFnv1aBasis, chain3 = kFnv1aBasis;

  /// Words data[0..Count), word k to chain k % 4.
  template <std::size_t Count> void words(const float* data) {
    for (std::size_t k = 0; k < Count; ++k) {
      std::uint32_t word;
      std::memcpy(&word, data + k, sizeof word);
      std::uint64_t& chain = k % 4 == 0 ? chain0 : k % 4 == 1 ? chain1 : k % 4 == 2 ? chain2 : chain3;
      chain = (chain ^ word) * 0x100000001B3ull;
    }
  }
  /// The chains folded a whole word at a time, so that each step stays one-to-one in its chain.
  std::uint64_t value() const {
    std::uint64_t hash = kFnv1aBasis;
    for (const std::uint64_t chain : {chain0, chain1, chain2, chain3}) hash = (hash ^ chain) * 0x100000001B3ull;
    return hash;
  }
};

}  // namespace verletpp
