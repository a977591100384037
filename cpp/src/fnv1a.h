#pragma once
// 64-bit FNV-1a over bytes: the state hash and the snapshot checksum; over 32-bit words
// (a quarter of the multiplies) where only a change matters: the sleepers' checksum.
#include <cstddef>
#include <cstdint>
#include <cstring>

namespace verletpp {

inline constexpr std::uint64_t kFnv1aBasis = 0xCBF29CE484222325ull;

inline void fnv1a(std::uint64_t& hash, const void* data, std::size_t size) {
  const auto* bytes = static_cast<const std::uint8_t*>(data);
  for (std::size_t k = 0; k < size; ++k) hash = (hash ^ bytes[k]) * 0x100000001B3ull;
}

inline void fnv1a_words(std::uint64_t& hash, const float* data, std::size_t count) {
  for (std::size_t k = 0; k < count; ++k) {
    std::uint32_t word;
    std::memcpy(&word, data + k, sizeof word);
    hash = (hash ^ word) * 0x100000001B3ull;
  }
}

}  // namespace verletpp
