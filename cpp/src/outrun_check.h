#pragma once
// The contact-list patch's check (contact_list_patch.cpp), four slots at a time or one: which
// slots lie further than their frame skin from their frame origin moved by the common motion,
// or further than their path margin from their own path (parked_reach), and the dynamic
// ones' offsets from their origins. Integration runs it on the positions it
// has just made (integrate.cpp); the patch runs it itself where integration could not.
#include <algorithm>
#include <cstdint>
#include <type_traits>
#include <vector>

#include "lanes.h"
#include "verletpp/contact_list.h"

namespace verletpp {

/// What the check compares against: frame origins and skins by slot, the common motion, and
/// the blocks it marks into (OutrunBlock::kSlots slots each, in slot order).
template <int D> struct OutrunCheck {
  const float* origin = nullptr;
  const float* skin = nullptr;
  Vec<D> common = Vec<D>::Zero();
  std::vector<OutrunBlock<D>>* blocks = nullptr;
  /// The paths (null: no slot's pairs rely on them): frame displacements and path margins by
  /// slot, the index of the pairs that rely on them (ContactList::path_parked_begin: a block
  /// without any skips the test), the substeps since the frame origins, and half the fall
  /// over them. A dynamic
  /// slot's path allows any part of the fall: it may stray by its margin plus half the fall
  /// from the path's middle.
  const float* motion = nullptr;
  const float* path_margin = nullptr;
  const std::uint32_t* path_parked_begin = nullptr;
  float steps = 0.0f;
  Vec<D> half_fall = Vec<D>::Zero();
  float half_fall_norm = 0.0f;
  /// Dynamic particles held still (sleepers): the skins' mean counts them, at zero motion,
  /// and so does the measured common motion (a pour onto a sleeping pile measured over the
  /// pour alone would mark every sleeper).
  std::int64_t held = 0;
};

/// Slots k..k + 3 at positions `at`, dynamic where `dynamic`: each lane as check_one does it
/// (the sums lane by lane, added up in lane order when the block ends: done).
template <int D> struct OutrunLanes {
  Lanes shift[D], sum[D];
  explicit OutrunLanes(const Vec<D>& common) {
    for (int c = 0; c < D; ++c) shift[c] = Lanes::all(common[c]), sum[c] = Lanes::all(0.0f);
  }
  VERLETPP_ALWAYS_INLINE void check_four(const OutrunCheck<D>& check, std::int64_t k, const Lanes (&at)[D], Mask dynamic,
                                         OutrunBlock<D>& block, bool paths) {
    Lanes off[D], strayed[D];
    load_next_rows<D>(check.origin + D * k, off);
    for (int c = 0; c < D; ++c) {
      off[c] = at[c] - off[c];
      sum[c] = sum[c] + select(dynamic, off[c], Lanes::all(0.0f));
      strayed[c] = off[c];
      off[c] = off[c] - shift[c];
    }
    block.dynamic += count_bits(dynamic.bits());
    const Lanes s = Lanes::load(check.skin + k);
    const int out = (s * s >= dot<D>(off, off)).bits() ^ 0xF;  // not within: a NaN is marked
    int strays = 0;
    if (paths) {
      Lanes motion[D];
      load_next_rows<D>(check.motion + D * k, motion);
      const Lanes steps = Lanes::all(check.steps), zero = Lanes::all(0.0f);
      for (int c = 0; c < D; ++c)
        strayed[c] = strayed[c] - steps * motion[c] - select(dynamic, Lanes::all(check.half_fall[c]), zero);
      const Lanes allowed = Lanes::load(check.path_margin + k) + select(dynamic, Lanes::all(check.half_fall_norm), zero);
      strays = ((allowed * allowed >= dot<D>(strayed, strayed)).bits() ^ 0xF) & ~out;
    }
    if ((out | strays) == 0) return;  // most fours: one branch, not eight
    for (int l = 0; l < 4; ++l) {
      if (out >> l & 1) block.marked.push_back(static_cast<std::uint32_t>(k + l));
      if (strays >> l & 1) block.strayed.push_back(static_cast<std::uint32_t>(k + l));
    }
  }
  void done(OutrunBlock<D>& block) const {
    for (int c = 0; c < D; ++c) {
      float lanes[4];
      sum[c].store(lanes);
      for (int l = 0; l < 4; ++l) block.offset[c] += lanes[l];
    }
  }
};

/// Slot k at position `at` (the slots no four-lane step covers).
template <int D>
inline void check_one(const OutrunCheck<D>& check, std::int64_t k, const Vec<D>& at, bool dynamic, OutrunBlock<D>& block,
                      bool paths) {
  const Vec<D> offset = at - row<D>(check.origin, k);
  if (dynamic) block.offset += offset.template cast<double>(), ++block.dynamic;
  const float s = check.skin[k];
  if (!((offset - check.common).squaredNorm() <= s * s)) {
    block.marked.push_back(static_cast<std::uint32_t>(k));
  } else if (paths) {
    const Vec<D> strayed = offset - check.steps * row<D>(check.motion, k) - (dynamic ? check.half_fall : Vec<D>(Vec<D>::Zero()));
    const float allowed = check.path_margin[k] + (dynamic ? check.half_fall_norm : 0.0f);
    if (!(strayed.squaredNorm() <= allowed * allowed)) block.strayed.push_back(static_cast<std::uint32_t>(k));
  }
}

/// The check's blocks over `count` slots, with `check.blocks` grown to hold them.
template <int D> std::int64_t outrun_blocks_for(const OutrunCheck<D>& check, std::int64_t count) {
  const std::int64_t blocks = (count + OutrunBlock<D>::kSlots - 1) / OutrunBlock<D>::kSlots;
  if (check.blocks->size() < static_cast<std::size_t>(blocks)) check.blocks->resize(blocks);
  return blocks;
}

/// Block b of the check over `count` slots: `four(k, at)` puts slots k..k + 3's positions in
/// `at` and says which are dynamic, `one(k, at)` does so for slot k alone. With `four` null,
/// every slot goes one at a time. `skip(k)` (optional) passes over slots k..k + 3 when they
/// would add nothing: held still, at their origins, none marked.
template <int D, class Four, class One, class Skip = std::nullptr_t>
VERLETPP_ALWAYS_INLINE void check_block(const OutrunCheck<D>& check, std::int64_t b, std::int64_t count, Four&& four,
                                        One&& one, Skip&& skip = nullptr) {
  OutrunBlock<D>& block = (*check.blocks)[b];
  block.marked.clear();
  block.strayed.clear();
  block.offset.setZero();
  block.dynamic = 0;
  std::int64_t k = b * OutrunBlock<D>::kSlots;
  const std::int64_t end = std::min(count, k + OutrunBlock<D>::kSlots);
  const bool paths = check.motion && check.path_parked_begin[k] != check.path_parked_begin[end];
  if constexpr (!std::is_null_pointer_v<std::decay_t<Four>>) {
    OutrunLanes<D> lanes(check.common);
    for (; k + 4 <= end; k += 4) {
      if constexpr (!std::is_null_pointer_v<std::decay_t<Skip>>)
        if (skip(k)) continue;
      Lanes at[D];
      const Mask dynamic = four(k, at);
      lanes.check_four(check, k, at, dynamic, block, paths);
    }
    lanes.done(block);
  }
  for (; k < end; ++k) {
    Vec<D> at;
    const bool dynamic = one(k, at);
    check_one<D>(check, k, at, dynamic, block, paths);
  }
}

}  // namespace verletpp
