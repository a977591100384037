// Stage 2a, between searches: the pairs a list misses when speeds change within its life.
//
// A list's skins predict each particle's motion from its displacement at the search, plus a
// margin. A particle that a landing stops, or a wall or a fast neighbour kicks, outruns that
// prediction and can meet a particle the list does not pair it with (the packaged pile's
// landing overlapped 0.84 r that way, 0.16 r with a search every substep). A pair closes by
// at most its two particles' motions relative to any common motion, so after each
// integration the particles further than their frame skin from where the list measured
// them (moved by a common motion) are marked (outrun_check.h, in the integration's pass),
// and every pair that can touch has a marked particle in it. Each marked particle is
// searched again around where it is, and the pairs the list lacks go behind its groups (the
// patch), solved one at a time after them. A marked particle stays searched, every substep,
// until the next search. When too many are marked (a pour's landing front), a new search is
// the cheaper way. A particle that strays from its own path, within its skin, needs no
// search: the list has all its pairs, and those that only the paths parked (parked_reach)
// go back among their groups' visited pairs.
#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdint>
#include <iterator>
#include <limits>
#include <vector>

#include "contact_solver.h"
#include "lanes.h"
#include "outrun_check.h"
#include "parallel.h"

namespace verletpp {
namespace {

/// Marked slots beyond which the patch gives way to a search: 1 / kMostMarked of the slots,
/// but at least kFewestMarked.
constexpr std::size_t kMostMarked = 32, kFewestMarked = 32;

/// Searched slots a chunk of the patch's search (a few microseconds of work).
constexpr std::size_t kSearchedAChunk = 8;

/// Strayed slots from which their unparking goes to the threads (a 3D pour of 100k strays a
/// few thousand a substep, about 0.2 us a pair, bound by memory latency).
constexpr std::size_t kStrayedOnThreads = 64;

std::uint64_t pair_key(std::uint32_t i, std::uint32_t j) {
  return i < j ? (std::uint64_t(i) << 32 | j) : (std::uint64_t(j) << 32 | i);
}

}  // namespace

template <int D>
bool prepare_outrun_check(ContactList<D>& list, const SortedParticles<D>& sorted, std::size_t count,
                          const Vec<D>& gravity_h2, std::int64_t held, OutrunCheck<D>& check) {
  if (list.rows.size() != count || count == 0 || sorted.frame_origin.size() != count * D ||
      sorted.frame_skin.size() != count)
    return false;
  check.origin = sorted.frame_origin.data();
  check.skin = sorted.frame_skin.data();
  check.blocks = &list.patch_blocks;
  check.held = held;
  if (!list.path_parked.empty() && sorted.path_margin.size() == count && sorted.frame_motion.size() == count * D) {
    check.motion = sorted.frame_motion.data();
    check.path_margin = sorted.path_margin.data();
    check.path_parked_begin = list.path_parked_begin.data();
    const float steps = static_cast<float>(list.offsets + 1);  // integrations since the frame origins
    check.steps = steps;
    check.half_fall = (0.5f * paths_fall(steps, 1.0f)) * gravity_h2;
    check.half_fall_norm = check.half_fall.norm();
  }
  // The common motion: any will do (a pair closes by at most its two particles' motions
  // relative to it), and the closer to the particles' own, the fewer are marked. The
  // dynamic particles' mean offset from their origins, extrapolated from the last two
  // checks (the origins' offset being zero); before the first, the free flight of the mean
  // motion over one substep.
  if (list.offsets == 0) {
    list.last_offset = list.offset_before = Vec<D>::Zero();
    check.common = list.mean_motion + gravity_h2;
  } else {
    check.common = 2.0f * list.last_offset - list.offset_before;
  }
  return true;
}

template <int D>
std::int64_t check_outrun_by_rows(ContactList<D>& list, const OutrunCheck<D>& check, const float* x, const float* w,
                                  int threads) {
  const std::int64_t n = static_cast<std::int64_t>(list.rows.size());
  const std::uint32_t* rows = list.rows.data();
  const int nt = static_cast<std::size_t>(n) < min_parallel_items(Work::Light) ? 1 : threads;
  return parallel_count(outrun_blocks_for(check, n), nt, [&](std::int64_t b) -> std::int64_t {
    check_block<D>(check, b, n, nullptr, [&](std::int64_t k, Vec<D>& at) {
      at = row<D>(x, rows[k]);
      return w[rows[k]] > 0.0f;
    });
    return static_cast<std::int64_t>(list.patch_blocks[b].marked.size() + list.patch_blocks[b].strayed.size());
  }, /*min_items=*/2);
}

template <int D>
std::int64_t patch_contact_list(ContactList<D>& list, SortedParticles<D>& sorted, const Grid<D>* grid,
                                const Particles<D>& p, const ContactContext& context, const float* x, const float* w,
                                const float* r, float max_radius, const OutrunCheck<D>& check, bool checked,
                                int threads) {
  const std::size_t n = list.rows.size();
  const std::int64_t blocks = outrun_blocks_for(check, static_cast<std::int64_t>(n));
  if (!checked) {
    // Integration could not run the check (its order was not the slots', or a sweep moved
    // particles after it): run it here, on the positions as they are.
    const int nt = n < min_parallel_items(Work::Trivial) ? 1 : threads;
    const Lanes zero = Lanes::all(0.0f);
    parallel_for(blocks, nt, [&](std::int64_t b) {
      check_block<D>(
          check, b, static_cast<std::int64_t>(n),
          [&](std::int64_t k, Lanes (&at)[D]) VERLETPP_ALWAYS_INLINE_LAMBDA {
            load_next_rows<D>(x + D * k, at);
            return Lanes::load(w + k) > zero;
          },
          [&](std::int64_t k, Vec<D>& at) {
            at = row<D>(x, k);
            return w[k] > 0.0f;
          });
    }, /*min_items=*/2);
  }
  const Vec<D> common = check.common;
  auto at_slot = [&](std::size_t k) { return Vec<D>(row<D>(x, k)); };  // where the substep solves from

  // The marks in slot order, and the measured common motion.
  std::vector<std::uint32_t> marked;
  Eigen::Matrix<double, D, 1> offset = Eigen::Matrix<double, D, 1>::Zero();
  std::int64_t dynamic = check.held;  // held still: zero offsets
  for (std::int64_t b = 0; b < blocks; ++b) {
    const OutrunBlock<D>& block = list.patch_blocks[b];
    marked.insert(marked.end(), block.marked.begin(), block.marked.end());
    offset += block.offset;
    dynamic += block.dynamic;
  }
  list.offset_before = list.last_offset;  // with nothing dynamic, the last measurement holds
  if (dynamic > 0) list.last_offset = (offset / double(dynamic)).template cast<float>();
  ++list.offsets;
  // A position gone non-finite leaves it to the search, which stops the step with an error.
  if (!list.last_offset.allFinite()) return -1;
  const std::uint32_t* rows = list.rows.data();
  // A slot that strays from its path, within its skin: the search found all its pairs, and
  // those that only the paths parked join their groups' visited pairs (as made where the
  // slot is now), swapped with each group's first parked pair. Its path is not checked again
  // this frame. The slots go in slot order and each one's pairs by index, so the swaps do
  // not depend on the threads.
  std::vector<std::uint32_t>& index = list.path_parked;
  const std::vector<std::uint32_t>& index_begin = list.path_parked_begin;
  auto reindex = [&](std::uint32_t slot, std::uint32_t from, std::uint32_t to) {
    for (std::uint32_t m = index_begin[slot]; m < index_begin[slot + 1]; ++m)
      if (index[m] == from) index[m] = to;
  };
  auto group_of_pair = [&](std::uint32_t e) {
    return static_cast<std::size_t>(std::upper_bound(list.group_begin.begin(), list.group_begin.end(), e) -
                                    list.group_begin.begin() - 1);
  };
  constexpr std::uint32_t kUnparked = std::numeric_limits<std::uint32_t>::max();
  constexpr std::size_t kAnyGroup = std::numeric_limits<std::size_t>::max();
  // Strayed slot k's pairs of group `only` (kAnyGroup: of every group); returns how many.
  auto unpark = [&](std::uint32_t k, std::size_t only) {
    const std::uint32_t first = only == kAnyGroup ? 0 : list.group_begin[only];
    const std::uint32_t end = only == kAnyGroup ? kUnparked : list.group_begin[only + 1];
    std::int64_t count = 0;
    sorted.path_margin[k] = std::numeric_limits<float>::infinity();
    std::sort(index.begin() + index_begin[k], index.begin() + index_begin[k + 1]);
    for (std::uint32_t m = index_begin[k]; m < index_begin[k + 1]; ++m) {
      const std::uint32_t e = index[m];
      if (e == kUnparked || e < first || e >= end) continue;
      const std::uint32_t i = list.pairs[e].a, j = list.pairs[e].b;
      reindex(i, e, kUnparked);
      reindex(j, e, kUnparked);
      const std::size_t g = only != kAnyGroup ? only : group_of_pair(e);
      const std::uint32_t to = list.group_awake_end[g]++;
      if (to != e) {
        const PairContact<D>& moved = list.pairs[to];
        reindex(moved.a, to, e);
        reindex(moved.b, to, e);
        list.pairs[e] = moved;
      }
      list.pairs[to] = make_pair<D>(r, i, j, rows[i], rows[j], p, context);
      ++count;
    }
    return count;
  };
  std::vector<std::uint32_t> strayed;
  for (std::int64_t b = 0; b < blocks; ++b)
    strayed.insert(strayed.end(), list.patch_blocks[b].strayed.begin(), list.patch_blocks[b].strayed.end());
  const std::size_t groups = list.group_begin.size() - 1;
  const bool by_column = grid && groups == static_cast<std::size_t>(grid->dims[0]);
  std::int64_t unparked = 0;
  if (by_column && threads > 1 && strayed.size() >= kStrayedOnThreads) {
    // On the threads, a group at a time, the groups of one parity at once. All that one
    // pair's unparking touches is its group's: its index and the one it swaps with, and
    // the index entries naming them, in the lists of its slots (its group's two columns).
    // A slot's list names pairs of two neighbouring groups, of opposite parities, and each
    // group's task walks the strayed slots of its columns in order and, at each, the sorted
    // list's entries of its own range: the order one thread walks them in, restricted to
    // the group, so the swaps are the same.
    std::atomic<std::int64_t> total{0};
    for (std::size_t parity = 0; parity < 2; ++parity)
      parallel_for(static_cast<std::int64_t>((groups - parity + 1) / 2), threads, [&](std::int64_t k) {
        const std::size_t g = parity + 2 * static_cast<std::size_t>(k);
        auto from = std::lower_bound(strayed.begin(), strayed.end(), grid->column_begin(g));
        auto to = std::lower_bound(from, strayed.end(), grid->column_begin(std::min(g + 2, groups)));
        std::int64_t count = 0;
        for (; from != to; ++from) count += unpark(*from, g);
        total.fetch_add(count, std::memory_order_relaxed);
      }, /*min_items=*/2);
    unparked = total.load(std::memory_order_relaxed);
  } else {
    for (const std::uint32_t k : strayed) unparked += unpark(k, kAnyGroup);
  }
  if (marked.empty() && list.patched_slots.empty()) return unparked;
  std::vector<std::uint32_t> searched;
  std::set_union(list.patched_slots.begin(), list.patched_slots.end(), marked.begin(), marked.end(),
                 std::back_inserter(searched));
  if (searched.size() > std::max(kFewestMarked, n / kMostMarked)) return -1;
  for (std::uint32_t k : searched)
    if (!at_slot(k).allFinite()) return -1;
  list.keepable = false;  // the next frame searches: a kept list would have to keep its patch

  std::int64_t added = 0;
  std::vector<std::uint8_t>& searching = list.patch_flags;  // 1 for the searched slots
  if (searching.size() != n) searching.assign(n, 0);
  for (std::uint32_t k : searched) searching[k] = 1;
  list.patched_slots = searched;

  // Whether the passes visit slots i < j's pair, from what put it there: the search's test (a
  // grid list's at its build, brute force's at its frame origin), and the parking's at the
  // frame origin (park_out_of_reach), which the pair's own impulse overrules: where that
  // decides, the pair is looked up in its group, the column of slot i (each column's search
  // pairs its slots with higher ones).
  const float* searched_at = grid ? sorted.origin.data() : sorted.frame_origin.data();
  const float* search_skin = grid ? sorted.skin.data() : sorted.frame_skin.data();
  const float* frame_origin = sorted.frame_origin.data();
  auto group_of = [&](std::uint32_t i) -> std::size_t {
    if (!by_column) return 0;
    std::size_t low = 0, high = groups;  // the last column whose first slot is at or before i
    while (high - low > 1) {
      const std::size_t middle = (low + high) / 2;
      (grid->column_begin(middle) <= i ? low : high) = middle;
    }
    return low;
  };
  auto visited = [&](std::uint32_t i, std::uint32_t j, std::uint32_t a, std::uint32_t b, float reach) {
    const float within = r[i] + r[j] + search_skin[i] + search_skin[j];
    if ((row<D>(searched_at, i) - row<D>(searched_at, j)).squaredNorm() >= within * within) return false;
    if (list.group_awake_end.empty()) return true;
    const float in_reach = parked_reach<D>(list, sorted, a, b, reach);
    if ((row<D>(frame_origin, a) - row<D>(frame_origin, b)).squaredNorm() < in_reach * in_reach) return true;
    const std::size_t g = group_of(i);
    for (std::uint32_t e = list.group_begin[g], end = list.awake_end(g); e < end; ++e)
      if (list.pairs[e].a == a && list.pairs[e].b == b) return true;
    return false;
  };

  // Whether searched slot i, at `at`, and slot j make a pair the list lacks: close enough
  // for the substep's pushes, not two sleepers', allowed to collide, neither patched nor
  // visited already. It only reads the list, so the searched slots can go to the threads.
  auto lacks = [&](std::uint32_t i, const Vec<D>& at, std::uint32_t j) {
    const float reach = (r[i] + r[j]) * (1.0f + kSkinMargin);  // the substep's pushes
    if ((at - at_slot(j)).squaredNorm() >= reach * reach) return false;
    const std::uint32_t ri = rows[i], rj = rows[j];
    if ((p.asleep[ri] && p.asleep[rj]) || !may_collide<D>(p, ri, rj, context)) return false;
    if (std::binary_search(list.patched_pairs.begin(), list.patched_pairs.end(), pair_key(i, j))) return false;
    const std::uint32_t a = ri < rj ? i : j, b = ri < rj ? j : i;  // as make_pair orients it
    return !visited(std::min(i, j), std::max(i, j), a, b, r[i] + r[j]);
  };
  auto add = [&](std::uint32_t i, std::uint32_t j) {
    const std::uint64_t key = pair_key(i, j);
    list.patched_pairs.insert(std::lower_bound(list.patched_pairs.begin(), list.patched_pairs.end(), key), key);
    list.pairs.push_back(make_pair<D>(r, i, j, rows[i], rows[j], p, context));
    ++added;
  };
  // Each pair is met once a substep, from one end: a pair of searched slots from the one
  // behind along x, a pair of a searched and an unsearched slot from its searched end. So
  // the searched slots go to the threads in fixed chunks, each chunk notes the pairs it
  // finds lacking, and they join the list chunk by chunk, in the order one thread would
  // have met them.
  const std::int64_t chunks = (static_cast<std::int64_t>(searched.size()) + kSearchedAChunk - 1) / kSearchedAChunk;
  std::vector<std::vector<std::array<std::uint32_t, 2>>>& found = list.patch_found;
  if (found.size() < static_cast<std::size_t>(chunks)) found.resize(chunks);
  auto in_chunks = [&](auto&& search) {
    parallel_for(chunks, threads, [&](std::int64_t c) {
      found[c].clear();
      for (std::size_t m = c * kSearchedAChunk, end = std::min(searched.size(), std::size_t(c + 1) * kSearchedAChunk);
           m < end; ++m)
        search(m, found[c]);
    }, /*min_items=*/4);  // a job costs a microsecond or two: a few searched slots stay inline
    for (std::int64_t c = 0; c < chunks; ++c)
      for (const std::array<std::uint32_t, 2>& pair : found[c]) add(pair[0], pair[1]);
  };
  // Searched slots with each other, by where they are going: sorted along x, each meets
  // those ahead of it within reach.
  std::vector<std::pair<float, std::uint32_t>> along(searched.size());
  for (std::size_t m = 0; m < searched.size(); ++m) along[m] = {at_slot(searched[m])[0], searched[m]};
  std::sort(along.begin(), along.end());
  in_chunks([&](std::size_t m, std::vector<std::array<std::uint32_t, 2>>& out) {
    const std::uint32_t i = along[m].second;
    const Vec<D> at = at_slot(i);
    const float ahead = along[m].first + (r[i] + max_radius) * (1.0f + kSkinMargin);
    for (std::size_t o = m + 1; o < along.size() && along[o].first < ahead; ++o)
      if (lacks(i, at, along[o].second)) out.push_back({i, along[o].second});
  });
  // The others by where the list's cells hold them: an unmarked slot stays within its skin
  // of there (and of its frame origin, with the drift to the keep).
  const Lanes push_margin = Lanes::all(1.0f + kSkinMargin);  // lacks()'s, for the substep's pushes
  auto search_around = [&](std::uint32_t i, std::vector<std::array<std::uint32_t, 2>>& out) {
    const Vec<D> at = at_slot(i);
    if (!grid) {
      for (std::uint32_t j = 0; j < n; ++j)
        if (!searching[j] && lacks(i, at, j)) out.push_back({i, j});
      return;
    }
    const Vec<D> centre = at - common - list.kept_drift;
    const float within = (r[i] + max_radius) * (1.0f + kSkinMargin) + list.largest_skin;
    // The cells as the grid's build numbers them (in double), a little wider for the rounding.
    const double reach = 1.0001 * double(within);
    Eigen::Matrix<std::int64_t, D, 1> low, high;
    for (int c = 0; c < D; ++c) {
      const double last = double(grid->dims[c] - 1), from = double(centre[c]) - double(grid->origin[c]);
      low[c] = static_cast<std::int64_t>(std::clamp(std::floor((from - reach) * grid->inverse_cell), 0.0, last));
      high[c] = static_cast<std::int64_t>(std::clamp(std::floor((from + reach) * grid->inverse_cell), 0.0, last));
    }
    // Visits the slots of cells first..last (one run along the last axis): lacks()'s
    // distance test four slots at a time, as its complement so that a NaN goes on as there,
    // then lacks() for those that pass (most are out of reach).
    Lanes at_lanes[D];
    for (int c = 0; c < D; ++c) at_lanes[c] = Lanes::all(at[c]);
    const Lanes r_i = Lanes::all(r[i]);
    auto visit_cells = [&](std::int64_t first, std::int64_t last) {
      std::uint32_t j = grid->cell_begin[first];
      const std::uint32_t end = grid->cell_begin[last + 1];
      for (; j + 4 <= end; j += 4) {
        Lanes others[D], delta[D];
        load_next_rows<D>(x + D * static_cast<std::size_t>(j), others);
        for (int c = 0; c < D; ++c) delta[c] = at_lanes[c] - others[c];
        const Lanes touch = (r_i + Lanes::load(r + j)) * push_margin;
        const int near = (dot<D>(delta, delta) >= touch * touch).bits() ^ 0xF;
        if (near == 0) continue;
        for (int l = 0; l < 4; ++l)
          if ((near >> l & 1) && !searching[j + l] && lacks(i, at, j + l)) out.push_back({i, j + l});
      }
      for (; j < end; ++j)
        if (!searching[j] && lacks(i, at, j)) out.push_back({i, j});
    };
    // Cells are x-major: cell = (x * dims[1] + y) * dims[2] + z.
    for (std::int64_t cx = low[0]; cx <= high[0]; ++cx) {
      if constexpr (D == 2) {
        visit_cells(cx * grid->dims[1] + low[1], cx * grid->dims[1] + high[1]);
      } else {
        for (std::int64_t cy = low[1]; cy <= high[1]; ++cy) {
          const std::int64_t z_line = (cx * grid->dims[1] + cy) * grid->dims[2];
          visit_cells(z_line + low[2], z_line + high[2]);
        }
      }
    }
  };
  in_chunks([&](std::size_t m, std::vector<std::array<std::uint32_t, 2>>& out) { search_around(searched[m], out); });
  for (std::uint32_t k : searched) searching[k] = 0;
  return added + unparked;
}

#define VERLETPP_INSTANTIATE(D)                                                                                   \
  template bool prepare_outrun_check<D>(ContactList<D>&, const SortedParticles<D>&, std::size_t, const Vec<D>&,  \
                                        std::int64_t, OutrunCheck<D>&);                                                        \
  template std::int64_t check_outrun_by_rows<D>(ContactList<D>&, const OutrunCheck<D>&, const float*,            \
                                                const float*, int);                                              \
  template std::int64_t patch_contact_list<D>(ContactList<D>&, SortedParticles<D>&, const Grid<D>*,              \
                                              const Particles<D>&, const ContactContext&, const float*,           \
                                              const float*, const float*, float,                                   \
                                              const OutrunCheck<D>&, bool, int);
VERLETPP_INSTANTIATE(2)
VERLETPP_INSTANTIATE(3)
#undef VERLETPP_INSTANTIATE

}  // namespace verletpp
