#pragma once
/// The colliders' broadphase: a uniform grid of their bounds, so that a particle tests only
/// the colliders near it (a level of thousands of boxes costs what the few near each sphere
/// cost). Answers are exactly the colliders whose bounds a box overlaps, or more, in ascending
/// index order, so what uses it gets the same contacts, in the same order, as a loop over all.
#include <algorithm>
#include <array>
#include <cstdint>
#include <vector>

#include "verletpp/colliders.h"

namespace verletpp {

template <int D> struct ColliderGrid {
  /// Fewer colliders than this are looped over: a grid would cost more than it saves.
  static constexpr std::size_t kMinColliders = 16;

  bool active = false;
  bool stale = true;  // the colliders' bounds changed since it was built (the world says so)
  Vec<D> origin = Vec<D>::Zero();
  float cell = 1.0f;
  std::array<std::int64_t, D> dims{};
  std::vector<std::uint32_t> begin;       // cell -> first entry (cells + 1)
  std::vector<std::uint32_t> entries;     // collider indices, ascending within a cell
  std::vector<std::uint32_t> everywhere;  // unbounded ones, or ones too big to bin, ascending

  /// Bins every collider's bounds grown by its sweep (a moving one's reach this frame).
  /// O(colliders); the world rebuilds it only when a collider is added, edited or moved.
  void build(const std::vector<Collider<D>>& colliders);

  /// visit(index) for every collider whose grown bounds may overlap [x - reach, x + reach],
  /// each once, ascending. `scratch` is the caller's (one per thread).
  template <typename Visit>
  void for_each_near(const Vec<D>& x, float reach, std::vector<std::uint32_t>& scratch, Visit&& visit) const {
    std::array<std::int64_t, D> lo{}, hi{};
    bool inside = true;
    for (int k = 0; k < D; ++k) {
      const float a = (x[k] - reach - origin[k]) / cell, b = (x[k] + reach - origin[k]) / cell;
      if (!(b >= 0.0f && a < static_cast<float>(dims[k]))) inside = false;
      lo[k] = std::clamp<std::int64_t>(static_cast<std::int64_t>(std::floor(a)), 0, dims[k] - 1);
      hi[k] = std::clamp<std::int64_t>(static_cast<std::int64_t>(std::floor(b)), 0, dims[k] - 1);
    }
    std::int64_t cells = 1;
    for (int k = 0; k < D; ++k) cells *= hi[k] - lo[k] + 1;
    if (!inside) {
      for (std::uint32_t i : everywhere) visit(i);
      return;
    }
    const std::uint32_t* first;
    const std::uint32_t* last;
    if (cells == 1) {  // the common case: one cell, already in order
      const std::int64_t at = index(lo);
      first = entries.data() + begin[at], last = entries.data() + begin[at + 1];
    } else {
      scratch.clear();
      std::array<std::int64_t, D> c = lo;
      for (;;) {
        const std::int64_t at = index(c);
        scratch.insert(scratch.end(), entries.begin() + begin[at], entries.begin() + begin[at + 1]);
        int k = 0;
        for (; k < D; ++k) {
          if (++c[k] <= hi[k]) break;
          c[k] = lo[k];
        }
        if (k == D) break;
      }
      std::sort(scratch.begin(), scratch.end());
      scratch.erase(std::unique(scratch.begin(), scratch.end()), scratch.end());
      first = scratch.data(), last = scratch.data() + scratch.size();
    }
    // Merge with `everywhere` (disjoint from the binned ones, both ascending).
    const std::uint32_t* other = everywhere.data();
    const std::uint32_t* other_end = everywhere.data() + everywhere.size();
    while (first != last || other != other_end) {
      if (other == other_end || (first != last && *first < *other)) visit(*first++);
      else visit(*other++);
    }
  }

 private:
  std::int64_t index(const std::array<std::int64_t, D>& c) const {
    std::int64_t at = 0;
    for (int k = D - 1; k >= 0; --k) at = at * dims[k] + c[k];
    return at;
  }
};

}  // namespace verletpp
