#pragma once
// The order in which a group's pairs are solved.
#include <algorithm>
#include <cstdint>
#include <vector>

namespace verletpp {

/// Reorders a group's pairs so that each shares no particle with the `kWindow` pairs just
/// before it, as far as the next `kLookahead` pairs allow. The solve stays Gauss-Seidel
/// (each pair sees the moves of those before it), but consecutive pairs no longer wait on
/// each other's results, so the core overlaps their square roots and divisions instead of
/// running one long chain through a particle's position. Pairs move only a few places, so
/// the group keeps its cell order (a pile is solved bottom up, as it is supported).
/// Deterministic: a function of the group's pairs alone.
/// `original` is scratch: it takes a copy of the pairs, and `pairs` keeps its own buffer (so
/// that each keeps the capacity it grew to).
template <typename Pair> void interleave_pairs(std::vector<Pair>& pairs, std::vector<Pair>& original) {
  constexpr int kWindow = 2, kLookahead = 8;
  const std::size_t n = pairs.size();
  if (n <= 2) return;
  original.assign(pairs.begin(), pairs.end());
  std::size_t written = 0;
  std::uint32_t recent[2 * kWindow];
  std::fill(recent, recent + 2 * kWindow, UINT32_MAX);
  int oldest = 0;  // the recent pair to forget next
  std::uint32_t pending[kLookahead];
  int count = 0;
  std::size_t next = 0;
  auto is_recent = [&](std::uint32_t slot) {
    for (int k = 0; k < 2 * kWindow; ++k)
      if (recent[k] == slot) return true;
    return false;
  };
  while (next < n || count > 0) {
    while (count < kLookahead && next < n) pending[count++] = static_cast<std::uint32_t>(next++);
    int pick = 0;
    for (int k = 0; k < count; ++k) {
      const Pair& c = original[pending[k]];
      if (!is_recent(c.a) && !is_recent(c.b)) {
        pick = k;
        break;
      }
    }
    const Pair& chosen = original[pending[pick]];
    pairs[written++] = chosen;
    recent[2 * oldest] = chosen.a;
    recent[2 * oldest + 1] = chosen.b;
    oldest = (oldest + 1) % kWindow;
    std::copy(pending + pick + 1, pending + count, pending + pick);
    --count;
  }
}

}  // namespace verletpp
