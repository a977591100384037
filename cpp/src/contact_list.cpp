// Stage 2a: the frame's candidate pairs, from the grid (or by brute force, the reference),
// with the impulses of the pairs that were already in contact carried over.
//
// A pair enters the list when its gap is smaller than the distance both particles can
// travel this frame (their skins), so the list stays right for every substep without a
// new search: the search runs once per frame instead of once per substep, and not at all
// in a frame that keeps the last frame's list (keep_contact_list).
#include <algorithm>
#include <array>
#include <atomic>
#include <cassert>
#include <cmath>
#include <limits>
#include <numeric>
#include <utility>

#include "contact.h"
#include "contact_solver.h"
#include "lanes.h"
#include "neighbour_ranges.h"
#include "parallel.h"
#include "stages.h"

namespace verletpp {
namespace {

/// Extra reach of a grid-built list: the room each particle has to drift before a later
/// frame must search again (keep_contact_list), kKeepFrames frames of its own motion
/// (relative to the common drift), at least kKeepMin and at most kKeepMax of its radius. A
/// pile at rest drifts a few micrometres a frame, so its list lasts hundreds of frames with
/// the least room; a chain still swinging beside a sleeping pile moves 5-70% of its radius
/// a frame (the reference scene's, frames 360-600: 0.34 r in the median frame, more than
/// 0.3 r in two frames of three), and its room lets the list last a few frames. The room is
/// given only while every particle moves less than kKeepMax of its radius in a frame, and
/// most less than kKeepMin (compute_skins). The cost is the more pairs just out of reach (the room of a
/// particle at rest stays small: a loose lattice lists twice the pairs at 0.3 r), which the
/// pair passes do not visit (park_out_of_reach), bigger cells for the search, and the
/// collider contacts in the extra reach, which the passes do visit.
constexpr float kKeepMin = 0.1f, kKeepMax = 1.0f, kKeepFrames = 3.0f;
/// The room is given only while at most 1 / kMostlyStill of the particles move more than
/// kKeepMin of their radius in a frame.
constexpr std::int64_t kMostlyStill = 10;
/// The paths park pairs (parked_reach) only where they park at least one pair for every
/// kPathsPay slots (park_out_of_reach).
constexpr std::size_t kPathsPay = 2;
/// At most one particle in kFewFast may outlive its skin's cap during a list's lifetime, in
/// a world of at least kFewFastFrom particles (compute_skins).
constexpr std::int64_t kFewFast = 64;
constexpr std::size_t kFewFastFrom = 1024;

/// The old list's impulses by lower row: for each row, (higher row, entry) of every pair
/// that carried an impulse. Rows are stable between frames (removing particles clears the list).
/// Each row's entries lie at the new list's slot of that row (`slot_of_row`), so that the
/// build, which makes its pairs in slot order, looks them up in nearly ascending order (by
/// row, a 3D pile's lookups missed the cache: half the time of making its pairs).
template <int D> struct CarriedImpulses {
  std::vector<std::uint32_t> begin;                       // slot -> first entry (slots + 1)
  std::vector<std::pair<std::uint32_t, PairContact<D>>> entries;
  std::vector<std::uint32_t> slot_of_row;                 // empty: slots are rows
  /// Inside a frame, collider contacts by row too: (row, contact) sorted by row.
  std::vector<std::pair<std::uint32_t, ColliderContact<D>>> collider_entries;

  std::uint32_t slot(std::uint32_t row) const { return slot_of_row.empty() ? row : slot_of_row[row]; }

  /// `new_rows`: the new list's row of each slot (null: the new list's slots are its rows).
  void collect(const ContactList<D>& old, std::size_t row_count, bool same_frame, int threads,
               const std::vector<std::uint32_t>* new_rows = nullptr) {
    slot_of_row.clear();
    if (new_rows != nullptr) {
      slot_of_row.resize(row_count);
      parallel_for(static_cast<std::int64_t>(new_rows->size()), threads, [&](std::int64_t k) {
        slot_of_row[(*new_rows)[k]] = static_cast<std::uint32_t>(k);
      }, Work::Trivial);
    }
    begin.assign(row_count + 1, 0);
    entries.clear();
    collider_entries.clear();
    if (same_frame && !old.collider_contacts.empty()) {
      for (std::size_t k = 0; k + 1 < old.collider_begin.size(); ++k)
        for (std::uint32_t e = old.collider_begin[k]; e < old.collider_begin[k + 1]; ++e)
          collider_entries.emplace_back(old.rows[k], old.collider_contacts[e]);
      std::stable_sort(collider_entries.begin(), collider_entries.end(),
                       [](const auto& a, const auto& b) { return a.first < b.first; });
    }
    if (old.pairs.empty() || old.rows.empty()) return;
    // The pairs that carry an impulse (a pile's contacts, a tenth of its list), found in
    // fixed blocks of the old list on the threads, each block's in list order with the new
    // slot of its lower row; then counted by slot and given their entries in that order on
    // one thread (integers only), and copied there on the threads.
    constexpr std::int64_t kBlock = 4096;
    const std::int64_t pair_count = static_cast<std::int64_t>(old.pairs.size());
    struct Carrying {
      std::uint32_t pair;
      std::uint32_t place;  // the new slot of its lower row, then its entry
    };
    std::vector<std::vector<Carrying>> carrying((pair_count + kBlock - 1) / kBlock);
    parallel_for(static_cast<std::int64_t>(carrying.size()), threads, [&](std::int64_t b) {
      for (std::int64_t e = b * kBlock, end = std::min(pair_count, e + kBlock); e < end; ++e)
        if (old.pairs[e].normal_impulse > 0.0f)
          carrying[b].push_back({static_cast<std::uint32_t>(e), slot(old.rows[old.pairs[e].a])});
    }, /*min_items=*/2);
    for (const std::vector<Carrying>& block : carrying)
      for (const Carrying& c : block) ++begin[c.place + 1];
    for (std::size_t r = 0; r < row_count; ++r) begin[r + 1] += begin[r];
    entries.resize(begin[row_count]);
    std::vector<std::uint32_t> fill(begin.begin(), begin.end() - 1);
    for (std::vector<Carrying>& block : carrying)
      for (Carrying& c : block) c.place = fill[c.place]++;
    parallel_for(static_cast<std::int64_t>(carrying.size()), threads, [&](std::int64_t b) {
      for (const Carrying& e : carrying[b]) {
        const PairContact<D>& c = old.pairs[e.pair];
        entries[e.place] = {old.rows[c.b], c};
      }
    }, /*min_items=*/2);
  }

  /// Copies the impulses of the pair of rows (ra, rb) into c when the old list had it;
  /// `slot_a` is ra's slot in the new list.
  void apply(std::uint32_t slot_a, std::uint32_t rb, PairContact<D>& c, bool same_frame) const {
    if (slot_a + 1 >= begin.size()) return;
    for (std::uint32_t k = begin[slot_a]; k < begin[slot_a + 1]; ++k) {
      if (entries[k].first != rb) continue;
      const PairContact<D>& old = entries[k].second;
      c.normal_impulse = old.normal_impulse;
      c.tangent_impulse = old.tangent_impulse;
      if (same_frame) {
        // A rebuild inside a frame keeps what restitution needs from the frame's start.
        c.approach = old.approach;
        c.max_normal_impulse = old.max_normal_impulse;
      }
      return;
    }
  }

  /// Two sleepers do not move: the pairs between them that carry an impulse are the old
  /// list's, as they were (in the last group, where no pass visits them). The grid search
  /// skips such pairs; those that carry nothing are found again once one of them wakes.
  void append_resting(ContactList<D>& list, const std::vector<std::uint8_t>& asleep, bool same_frame) const {
    const std::size_t rows = begin.size() - 1;
    for (std::uint32_t ra = 0; ra < rows; ++ra) {
      if (!asleep[ra]) continue;
      for (std::uint32_t k = begin[slot(ra)]; k < begin[slot(ra) + 1]; ++k) {
        const std::uint32_t rb = entries[k].first;
        if (!asleep[rb]) continue;
        PairContact<D> c = entries[k].second;
        c.a = slot(ra);
        c.b = slot(rb);
        if (!same_frame) c.approach = c.max_normal_impulse = 0.0f;  // what a new entry starts with
        list.pairs.push_back(c);
      }
    }
    list.group_begin.back() = static_cast<std::uint32_t>(list.pairs.size());
  }

  /// Restitution's data for collider contact c of row `row`, from earlier in the frame.
  void apply(std::uint32_t row, ColliderContact<D>& c) const {
    auto at = std::lower_bound(collider_entries.begin(), collider_entries.end(), row,
                               [](const auto& entry, std::uint32_t r) { return entry.first < r; });
    for (; at != collider_entries.end() && at->first == row; ++at)
      if (at->second.collider == c.collider) {
        c.approach = at->second.approach;
        c.max_normal_impulse = at->second.max_normal_impulse;
        return;
      }
  }
};

/// Per-particle skins for the list's lifetime: as many substeps of motion (up to
/// `substeps`) as keep every pair skin under `cap`, at least one. A pair can close by at
/// most the sum of its two particles' motions relative to any common velocity, so pair
/// skins are measured against the dynamic particles' mean displacement (a pour, which falls
/// as one, needs no more than a pile at rest); gravity, which both feel, cancels, except
/// against kinematic particles, whose skins carry it. Collider skins are absolute
/// (colliders are still) and uncapped: a collider contact costs no grid cell. Each adds a
/// margin for the speeds the frame's contacts change. A skin is computed where it is read
/// (in slot order), so no array holds them by row.
template <int D> struct Skins {
  Vec<D> mean = Vec<D>::Zero();  // of the dynamic particles' displacements
  float substeps = 1.0f;         // the list's lifetime, as a factor
  float fall = 0.0f;             // a free fall from rest over the lifetime
  float cap = 0.0f;
  bool keep = false;             // the list gets room to drift
  float frame = 1.0f;            // substeps in a frame
  float largest = 0.0f;          // the largest pair skin
  bool paths_may_park = true;    // some pair's paths may keep it further apart than its skins

  /// Particle i's displacement relative to the common motion, which its pair skin grows with.
  float relative(const Particles<D>& p, std::size_t i) const {
    return (Vec<D>(row<D>(p.displacement.data(), i)) - mean).norm();
  }
  /// What the lifetime's motion needs, for a particle that `moved` that much relative to
  /// the common motion, of radius r and inverse mass w.
  float pair_needed(float moved, float r, float w) const {
    return std::min(substeps * moved + (w <= 0.0f ? fall : 0.0f) + kSkinMargin * r, cap);
  }
  /// The room to drift (kKeepMin and kKeepMax of the radius r), or none.
  float room(float moved, float r) const {
    return keep ? std::clamp(kKeepFrames * frame * moved, kKeepMin * r, kKeepMax * r) : 0.0f;
  }
  // (Without room, no norm to take.)
  float room(const Particles<D>& p, std::size_t i) const { return keep ? room(relative(p, i), p.radius[i]) : 0.0f; }
  /// The list's skin: what the motion needs and the room to drift.
  float with_room(float needed, float drift_room) const { return std::min(needed + drift_room, cap); }
  float pair(const Particles<D>& p, std::size_t i) const {
    const float moved = relative(p, i);  // once, for both
    return with_room(pair_needed(moved, p.radius[i], p.inverse_mass[i]), room(moved, p.radius[i]));
  }
  float collider_needed(const Particles<D>& p, std::size_t i) const {
    const bool kinematic = p.inverse_mass[i] <= 0.0f;
    return substeps * row<D>(p.displacement.data(), i).norm() + (kinematic ? 0.0f : fall) + kSkinMargin * p.radius[i];
  }
  float collider(const Particles<D>& p, std::size_t i) const { return collider_needed(p, i) + room(p, i); }

  // The same in lanes, each lane computing as the one-particle code does (`motion` being
  // the displacements, `moved` relative() and `kinematic` w <= 0).
  Lanes relative(const Lanes (&motion)[D]) const {
    Lanes off[D];
    for (int c = 0; c < D; ++c) off[c] = motion[c] - Lanes::all(mean[c]);
    return sqrt(dot<D>(off, off));
  }
  Lanes pair_needed(Lanes moved, Lanes r, Mask kinematic) const {
    const Lanes fall_or_none = select(kinematic, Lanes::all(fall), Lanes::all(0.0f));
    return min(Lanes::all(substeps) * moved + fall_or_none + Lanes::all(kSkinMargin) * r, Lanes::all(cap));
  }
  Lanes room(Lanes moved, Lanes r) const {
    if (!keep) return Lanes::all(0.0f);
    const Lanes wanted = Lanes::all(kKeepFrames * frame) * moved;  // std::clamp:
    const Lanes least = Lanes::all(kKeepMin) * r, most = Lanes::all(kKeepMax) * r;
    return select(wanted < least, least, select(most < wanted, most, wanted));
  }
  Lanes with_room(Lanes needed, Lanes drift_room) const { return min(needed + drift_room, Lanes::all(cap)); }
  Lanes collider_needed(const Lanes (&motion)[D], Lanes r, Mask kinematic) const {
    const Lanes fall_or_none = select(kinematic, Lanes::all(0.0f), Lanes::all(fall));
    return Lanes::all(substeps) * sqrt(dot<D>(motion, motion)) + fall_or_none + Lanes::all(kSkinMargin) * r;
  }
};

/// The mean of vector_of(k) over k in [0, n) where row_of(k) is a dynamic particle, summed
/// in double: in fixed blocks (on the threads; one block, under kBlock, runs inline), then the
/// blocks' sums in block order, so the bits do not depend on threads.
template <int D, typename RowOf, typename VectorOf>
Vec<D> mean_over_dynamic(const Particles<D>& p, std::size_t n, int threads, RowOf&& row_of, VectorOf&& vector_of) {
  using Sum = Eigen::Matrix<double, D, 1>;
  constexpr std::int64_t kBlock = 4096;
  const std::int64_t blocks = (static_cast<std::int64_t>(n) + kBlock - 1) / kBlock;
  std::vector<std::pair<Sum, std::size_t>> part(blocks, {Sum::Zero(), 0});
  parallel_for(blocks, threads, [&](std::int64_t b) {
    Sum sum = Sum::Zero();
    std::size_t dynamic = 0;
    for (std::size_t k = b * kBlock, end = std::min<std::size_t>(n, (b + 1) * kBlock); k < end; ++k)
      if (p.inverse_mass[row_of(k)] > 0.0f) sum += Vec<D>(vector_of(k)).template cast<double>(), ++dynamic;
    part[b] = {sum, dynamic};
  }, /*min_items=*/2);
  Sum sum = Sum::Zero();
  std::size_t dynamic = 0;
  for (const auto& [block_sum, block_dynamic] : part) sum += block_sum, dynamic += block_dynamic;
  return dynamic ? Vec<D>((sum / double(dynamic)).template cast<float>()) : Vec<D>::Zero();
}

template <int D> Vec<D> mean_dynamic_displacement(const Particles<D>& p, std::size_t n, int threads) {
  return mean_over_dynamic<D>(p, n, threads, [](std::size_t i) { return i; },
                              [&](std::size_t i) { return row<D>(p.displacement.data(), i); });
}

/// The skins of a list that lasts as many substeps as keep every pair skin under `cap`, but
/// those of a few fast particles (a fast landing front rebuilds it every few substeps, not
/// every one); skins that still exceed `cap` are capped. The room to drift (`keep`, Skins::room) is given
/// only when every particle moves less than kKeepMax of its radius in a frame (relative to
/// the common motion) and most less than kKeepMin, and takes what the cap leaves, never
/// substeps. Returns the substeps the list lasts.
template <int D>
int compute_skins(const Particles<D>& p, std::size_t n, int substeps, float gravity_h2, float cap, bool keep,
                  Skins<D>& skins, int threads) {
  skins.mean = mean_dynamic_displacement(p, n, threads);
  skins.cap = cap;
  const float all = static_cast<float>(substeps);
  // The lifetime: each particle's skin after k substeps, k * motion (+ k^2 * fall for
  // kinematic ones) + margin, must stay under the cap. Each particle's limit is its own, so
  // the shortest is the same whatever blocks the particles are taken in (min, max and
  // "and" are exact in any order), and the blocks go to the threads.
  constexpr std::int64_t kBlock = 2048;
  const std::int64_t blocks = (static_cast<std::int64_t>(n) + kBlock - 1) / kBlock;
  struct Limits {
    float lifetime, largest;
    float relative;       // the largest relative motion of a dynamic particle
    bool kinematic;       // any kinematic particle
    bool still;          // every particle drifts less than kKeepMax of its radius in a frame
    std::int64_t moving;  // particles that drift more than kKeepMin of it
    std::int64_t tight;   // particles whose skins would pass the cap within twice the substeps
  };
  std::vector<Limits> limits(blocks, Limits{all, 0.0f, 0.0f, false, true, 0, 0});
  auto block_range = [&](std::int64_t b) {
    return std::pair<std::size_t, std::size_t>(b * kBlock, std::min<std::size_t>(n, (b + 1) * kBlock));
  };
  const int nt = n < min_parallel_items(Work::Light) ? 1 : threads;
  // Skins::relative of particles i..i+3.
  auto relative_of_four = [&](std::size_t i) VERLETPP_ALWAYS_INLINE_LAMBDA {
    Lanes motion[D];
    load_next_rows<D>(p.displacement.data() + D * i, motion);
    return skins.relative(motion);
  };
  // Each block works in locals and writes its limits once (neighbouring blocks share a cache line).
  parallel_for(blocks, nt, [&](std::int64_t b) {
    float lifetime = all, most_relative = 0.0f;
    bool still = true, kinematic = false;
    std::int64_t moving = 0, tight = 0;
    auto [i, end] = block_range(b);
    // Four particles at a time in lanes, each lane as the one-particle loop below does it;
    // min, max, "and" and the counts come out the same in any order.
    const Lanes zero = Lanes::all(0.0f), frames = Lanes::all(all), twice = Lanes::all(2.0f * all);
    const Lanes lifetime_fall = Lanes::all(0.5f * gravity_h2);
    Lanes lifetimes = frames, most_relatives = zero;
    int still_lanes = 0xF, kinematic_lanes = 0;
    for (; i + 4 <= end; i += 4) {
      const Lanes relative = relative_of_four(i);
      const Lanes w = Lanes::load(p.inverse_mass.data() + i), r = Lanes::load(p.radius.data() + i);
      const Mask kinematic_here = zero >= w;
      kinematic_lanes |= kinematic_here.bits();
      most_relatives = select(w > zero, max(most_relatives, relative), most_relatives);
      const Lanes drift = frames * relative;
      still_lanes &= (Lanes::all(kKeepMax) * r >= drift).bits();
      moving += count_bits((drift > Lanes::all(kKeepMin) * r).bits());
      const Lanes room = Lanes::all(cap) - Lanes::all(kSkinMargin) * r;
      const Lanes fall = select(kinematic_here, lifetime_fall, zero);
      const Lanes falling = (sqrt(relative * relative + Lanes::all(4.0f) * fall * max(room, zero)) - relative) /
                            (Lanes::all(2.0f) * fall);
      const Lanes limit = select(fall > zero, falling,
                                 select(Lanes::all(2.0f) * relative * frames > room, room / relative, twice));
      lifetimes = min(lifetimes, limit);
      tight += 4 - count_bits((limit >= twice).bits());  // a NaN too
    }
    float lanes[4];
    lifetimes.store(lanes);
    for (float l : lanes) lifetime = std::min(lifetime, l);
    most_relatives.store(lanes);
    for (float l : lanes) most_relative = std::max(most_relative, l);
    still = still_lanes == 0xF;
    kinematic = kinematic_lanes != 0;
    for (; i < end; ++i) {
      const float relative = skins.relative(p, i);
      kinematic = kinematic || p.inverse_mass[i] <= 0.0f;
      if (p.inverse_mass[i] > 0.0f) most_relative = std::max(most_relative, relative);
      still = still && all * relative <= kKeepMax * p.radius[i];
      moving += all * relative > kKeepMin * p.radius[i];
      const float room = cap - kSkinMargin * p.radius[i];
      const float fall = p.inverse_mass[i] <= 0.0f ? 0.5f * gravity_h2 : 0.0f;
      float limit = 2.0f * all;  // or more
      if (fall > 0.0f)
        limit = (std::sqrt(relative * relative + 4.0f * fall * std::max(room, 0.0f)) - relative) / (2.0f * fall);
      else if (2.0f * relative * all > room)
        limit = room / relative;
      lifetime = std::min(lifetime, limit);
      tight += !(limit >= 2.0f * all);  // a NaN too
    }
    limits[b].lifetime = lifetime;
    limits[b].tight = tight;
    limits[b].relative = most_relative;
    limits[b].kinematic = kinematic;
    limits[b].still = still;
    limits[b].moving = moving;
  }, /*min_items=*/2);
  float lifetime = all, most_relative = 0.0f;
  bool still = true, kinematic = false;
  std::int64_t moving = 0, tight = 0;
  for (const Limits& block : limits) {
    lifetime = std::min(lifetime, block.lifetime), still = still && block.still, moving += block.moving;
    most_relative = std::max(most_relative, block.relative), kinematic = kinematic || block.kinematic;
    tight += block.tight;
  }
  // A few fast particles (a shot, a straggler falling past a resting level) do not cut the
  // list's life short for all the others, if those could last twice the substeps under
  // the cap (longer skins would list many more pairs): the few are capped, and the patch's
  // check marks and searches each once it outruns its skin, where a search inside the frame
  // would cost the whole world's build. A small world's build costs little: none are let
  // through there (a constant, not the threads' threshold, which must not change results).
  const std::int64_t few = n < kFewFastFrom ? 0 : static_cast<std::int64_t>(n) / kFewFast;
  if (tight <= few) lifetime = all;
  const int k = std::clamp(static_cast<int>(std::max(lifetime, 1.0f)), 1, substeps);
  // Room to drift pays only where the next frame can keep the list: not while much moves. A
  // few moving particles (a chain swinging beside a pile at rest) get room of their own; a
  // pour, where most particles move and no list survives a frame, gets none.
  skins.keep = keep && still && moving * kMostlyStill <= static_cast<std::int64_t>(n);
  skins.frame = all;
  skins.substeps = static_cast<float>(k);
  skins.fall = 0.5f * skins.substeps * skins.substeps * gravity_h2;
  // A pair parks by its paths only where its frame skins, less the margins, pass the
  // paths' fall (parked_reach): a dynamic particle's is at most lifetime * its relative motion.
  skins.paths_may_park = kinematic || 2.0f * skins.substeps * most_relative > paths_fall(skins.substeps, gravity_h2);
  parallel_for(blocks, nt, [&](std::int64_t b) {
    float largest = 0.0f;
    auto [i, end] = block_range(b);
    Lanes largest_lanes = Lanes::all(0.0f);
    for (; i + 4 <= end; i += 4) {
      const Lanes w = Lanes::load(p.inverse_mass.data() + i), r = Lanes::load(p.radius.data() + i);
      const Lanes moved = relative_of_four(i);
      const Lanes skin = skins.with_room(skins.pair_needed(moved, r, Lanes::all(0.0f) >= w), skins.room(moved, r));
      largest_lanes = max(largest_lanes, skin);
    }
    float lanes[4];
    largest_lanes.store(lanes);
    for (float l : lanes) largest = std::max(largest, l);
    for (; i < end; ++i) largest = std::max(largest, skins.pair(p, i));
    limits[b].largest = largest;
  }, /*min_items=*/2);
  skins.largest = 0.0f;
  for (const Limits& block : limits) skins.largest = std::max(skins.largest, block.largest);
  return k;
}

/// Calls add(i, j) for every slot j in [begin, end), ascending, whose gap to slot i is
/// within the two skins. The distance tests run first, over blocks of slots, four at a time
/// in lanes, and only the near ones go on. A range's last one to three slots go as a four
/// too, the lanes past its end masked off, where the arrays (`count` slots) reach that far:
/// a grid cell's run is a few slots, so the tail is most of the tests.
/// Each lane tests as the one-slot loop does, so the pairs found are the same.
/// `kBelow`: the slots j are below slot i, so the skins are summed as j's own search sums
/// them (its radius, i's, its skin, i's), and the pairs found are the same as from there.
template <int D, bool kBelow = false, typename Add>
inline void for_each_within(const float* x, const float* r, const float* s, std::uint32_t count, std::uint32_t i,
                            std::uint32_t begin, std::uint32_t end, Add&& add) {
  constexpr std::uint32_t kBlock = 32;
  const Vec<D> at = row<D>(x, i);
  Lanes at_lanes[D];
  for (int k = 0; k < D; ++k) at_lanes[k] = Lanes::all(at[k]);
  const Lanes r_i = Lanes::all(r[i]), s_i = Lanes::all(s[i]);
  std::uint32_t near[kBlock];
  for (std::uint32_t first = begin; first < end; first += kBlock) {
    const std::uint32_t last = std::min(end, first + kBlock);
    std::uint32_t found = 0, j = first;
    for (; j < last && j + 4 <= count; j += 4) {
      Lanes delta[D];
      load_next_rows<D>(x + D * static_cast<std::size_t>(j), delta);
      for (int k = 0; k < D; ++k) delta[k] = at_lanes[k] - delta[k];
      const Lanes within = kBelow ? r_i + Lanes::load(r + j) + Lanes::load(s + j) + s_i
                                  : r_i + Lanes::load(r + j) + s_i + Lanes::load(s + j);
      int close = (dot<D>(delta, delta) < within * within).bits();
      if (last - j < 4) close &= (1 << (last - j)) - 1;
      if (close == 0) continue;  // most fours: the compaction below is four dependent adds
      for (int l = 0; l < 4; ++l) {
        near[found] = j + l;
        found += close >> l & 1;
      }
    }
    for (; j < last; ++j) {
      const float within = kBelow ? r[i] + r[j] + s[j] + s[i] : r[i] + r[j] + s[i] + s[j];
      near[found] = j;
      found += (at - row<D>(x, j)).squaredNorm() < within * within;
    }
    for (std::uint32_t k = 0; k < found; ++k) add(i, near[k]);
  }
}

/// The search of a world that mostly sleeps (a pile at rest, a chain swinging beside it):
/// the forward search meets a pair from its lower slot, and passes over pairs of two
/// sleepers, so every pair it keeps has an awake slot. Here only the awake slots search,
/// all their neighbours: a pair goes to the column of its lower slot, is tested as from
/// there, and is taken from its lower end where both are awake. Each column's pairs, sorted,
/// are then in the forward search's order (its slot, then its partners, ascending), so the
/// list is the same. `asleep(slot)` says whether a slot sleeps, and `keeps(lower, higher)`
/// is the forward search's test of a pair after the skins'.
template <int D, typename Asleep, typename Keeps>
void search_from_awake_slots(ContactList<D>& list, const Grid<D>& grid, const std::vector<std::uint32_t>& awake,
                             Asleep&& asleep, const float* x, const float* r, const float* s, std::uint32_t count,
                             Keeps&& keeps) {
  const std::int64_t columns = grid.dims[0];
  for (std::int64_t column = 0; column < columns; ++column) list.scratch[column].clear();
  const std::uint32_t* cell_begin = grid.cell_begin.data();
  const std::int64_t last_axis = grid.dims[D - 1], per_column = grid.cells_per_column();
  for (const std::uint32_t a : awake) {
    const std::int64_t cell =
        std::upper_bound(grid.cell_begin.begin(), grid.cell_begin.end(), a) - grid.cell_begin.begin() - 1;
    const std::int64_t cx = cell / per_column, along = cell % last_axis;
    const std::int64_t first = std::max<std::int64_t>(along - 1, 0), last = std::min<std::int64_t>(along + 1, last_axis - 1);
    // Each run of cells along the last axis in the neighbourhood: its slots below a, then above.
    auto run = [&](std::int64_t column, std::int64_t line) {
      const std::uint32_t begin = cell_begin[line + first], end = cell_begin[line + last + 1];
      std::vector<std::array<std::uint32_t, 2>>& below = list.scratch[column];
      for_each_within<D, true>(x, r, s, count, a, begin, std::min(end, a), [&](std::uint32_t, std::uint32_t j) {
        if (asleep(j) && keeps(j, a)) below.push_back({j, a});  // an awake j meets a itself
      });
      std::vector<std::array<std::uint32_t, 2>>& above = list.scratch[cx];
      for_each_within<D>(x, r, s, count, a, std::max(begin, a + 1), end, [&](std::uint32_t, std::uint32_t j) {
        if (keeps(a, j)) above.push_back({a, j});
      });
    };
    for (std::int64_t column = std::max<std::int64_t>(cx - 1, 0); column <= std::min(cx + 1, columns - 1); ++column) {
      if constexpr (D == 2) {
        run(column, column * last_axis);
      } else {
        const std::int64_t y = (cell / last_axis) % grid.dims[1];
        for (std::int64_t line_y = std::max<std::int64_t>(y - 1, 0); line_y <= std::min<std::int64_t>(y + 1, grid.dims[1] - 1);
             ++line_y)
          run(column, (column * grid.dims[1] + line_y) * last_axis);
      }
    }
  }
  for (std::int64_t column = 0; column < columns; ++column) std::sort(list.scratch[column].begin(), list.scratch[column].end());
}

/// Copies motion, radius and inverse mass into slot order and computes the skins there:
/// four slots at a time in lanes, each lane computing as the one-slot code does.
template <int D>
void gather_frame_arrays(const Particles<D>& p, const Skins<D>& skins, const std::vector<std::uint32_t>& rows,
                         SortedParticles<D>& s, int threads) {
  const std::int64_t n = static_cast<std::int64_t>(p.size());
  s.position.resize(n * D);
  s.displacement.resize(n * D);
  s.radius.resize(n);
  s.inverse_mass.resize(n);
  s.skin.resize(n);
  s.collider_skin.resize(n);
  s.origin.resize(n * D);
  s.frame_skin.resize(n);
  s.frame_origin.resize(n * D);
  s.frame_motion.resize(n * D);
  auto one = [&](std::int64_t k) {
    const std::size_t i = rows[k];
    row<D>(s.position.data(), k) = row<D>(p.position.data(), i);
    row<D>(s.origin.data(), k) = row<D>(p.position.data(), i);
    row<D>(s.frame_origin.data(), k) = row<D>(p.position.data(), i);
    row<D>(s.displacement.data(), k) = row<D>(p.displacement.data(), i);
    row<D>(s.frame_motion.data(), k) = row<D>(p.displacement.data(), i);
    s.radius[k] = p.radius[i];
    s.inverse_mass[k] = p.inverse_mass[i];
    const float moved = skins.relative(p, i);
    s.frame_skin[k] = skins.pair_needed(moved, p.radius[i], p.inverse_mass[i]);
    const float drift_room = skins.room(moved, p.radius[i]);  // once, for both skins
    s.skin[k] = skins.with_room(s.frame_skin[k], drift_room);
    s.collider_skin[k] = skins.collider_needed(p, i) + drift_room;
  };
  auto four = [&](std::int64_t k) {
    const std::uint32_t i[4] = {rows[k], rows[k + 1], rows[k + 2], rows[k + 3]};
    Lanes at[D], motion[D];
    load_rows<D>(p.position.data(), i, at);
    load_rows<D>(p.displacement.data(), i, motion);
    for (float* field : {s.position.data(), s.origin.data(), s.frame_origin.data()}) store_next_rows<D>(field + D * k, at);
    store_next_rows<D>(s.displacement.data() + D * k, motion);
    store_next_rows<D>(s.frame_motion.data() + D * k, motion);
    const Lanes r = lanes_of([&](int l) VERLETPP_ALWAYS_INLINE_LAMBDA { return p.radius[i[l]]; });
    const Lanes w = lanes_of([&](int l) VERLETPP_ALWAYS_INLINE_LAMBDA { return p.inverse_mass[i[l]]; });
    r.store(s.radius.data() + k);
    w.store(s.inverse_mass.data() + k);
    const Mask kinematic = Lanes::all(0.0f) >= w;
    const Lanes moved = skins.relative(motion);
    const Lanes frame_skin = skins.pair_needed(moved, r, kinematic);
    const Lanes drift_room = skins.room(moved, r);
    frame_skin.store(s.frame_skin.data() + k);
    skins.with_room(frame_skin, drift_room).store(s.skin.data() + k);
    (skins.collider_needed(motion, r, kinematic) + drift_room).store(s.collider_skin.data() + k);
  };
  const std::int64_t fours = n / 4;
  parallel_for(fours + 1, threads, [&](std::int64_t item) {
    if (item < fours) return four(4 * item);
    for (std::int64_t k = 4 * fours; k < n; ++k) one(k);
  }, min_parallel_items(Work::Light) / 4);
}

/// True when every pair passes the collision filters: all particles share one group and
/// one mask, and the two overlap.
template <int D> bool filters_pass_all(const Particles<D>& p) {
  if (p.size() == 0) return true;
  const std::uint32_t group = p.collision_group[0], mask = p.collision_mask[0];
  if (!(group & mask)) return false;
  bool same = true;
  for (std::size_t i = 0; i < p.size(); ++i) same &= (p.collision_group[i] == group) & (p.collision_mask[i] == mask);
  return same;
}

/// Lays the per-group scratch lists out one after the other as the list's pairs, each
/// made by make(slot_a, slot_b) (the groups in parallel: a pile's pairs are megabytes).
template <int D, typename Make>
void concatenate(ContactList<D>& list, std::size_t groups, int threads, Make&& make) {
  list.group_begin.assign(groups + 1, 0);
  list.group_awake_end.clear();  // a new list: park_out_of_reach or hold_sleepers sets these again
  list.group_batched_end.clear();  // and form_batches these
  list.group_batched_for.clear();
  list.awake_slots.clear();
  list.awake_fours.clear();
  for (std::size_t g = 0; g < groups; ++g)
    list.group_begin[g + 1] = list.group_begin[g] + static_cast<std::uint32_t>(list.scratch[g].size());
  list.pairs.resize(list.group_begin[groups]);
  const int nt = list.pairs.size() < min_parallel_items(Work::Light) ? 1 : threads;
  parallel_for(static_cast<std::int64_t>(groups), nt, [&](std::int64_t g) {
    PairContact<D>* out = list.pairs.data() + list.group_begin[g];
    for (const std::array<std::uint32_t, 2>& slots : list.scratch[g]) *out++ = make(slots[0], slots[1]);
  }, /*min_items=*/2);
}

/// A list with no pair parked by the paths: no path is checked.
template <int D> void park_none_by_paths(ContactList<D>& list, SortedParticles<D>& sorted) {
  list.parks_by_paths = false;
  list.path_parked_begin.clear();
  list.path_parked.clear();
  sorted.path_margin.clear();
}

/// Visits the groups' pair ranges [begin, end) that `range(g)` gives, the groups of one
/// column parity at once on threads (they share no slot), the last group, which holds the
/// sleepers' resting pairs, alone. One thread: in list order.
template <int D, typename Range, typename Visit>
void for_each_group_by_parity(const ContactList<D>& list, int threads, Range&& range, Visit&& visit) {
  const std::int64_t groups = static_cast<std::int64_t>(list.group_begin.size()) - 1;
  if (threads == 1) {
    for (std::int64_t g = 0; g < groups; ++g) visit(range(g));
    return;
  }
  const std::int64_t last = groups - 1;
  for (int parity = 0; parity < 2; ++parity)
    parallel_for((last - parity + 1) / 2, threads, [&](std::int64_t k) { visit(range(parity + 2 * k)); },
                 /*min_items=*/2);
  if (last >= 0) visit(range(last));
}

/// Moves each group's pairs that cannot touch before the list's lifetime ends (apart by more
/// than parked_reach, and carrying nothing) behind the others, where the passes do not visit
/// them (`group_awake_end`): the room to drift would cost every pass of every substep
/// otherwise. Stable: the pairs in reach keep their order (a pair that comes back into reach
/// in a kept list goes behind them). Sets the path margins of the slots in pairs that only
/// the paths park. `new_frame`: also give every pair restitution's notes as a new frame's
/// (no push yet, no approach: the pair notes it at its first push, note_approach).
template <int D>
void park_out_of_reach(ContactList<D>& list, SortedParticles<D>& sorted, float gravity_h2, bool new_frame,
                       int threads) {
  const std::size_t groups = list.group_begin.size() - 1;
  list.group_awake_end.resize(groups);
  const float life = static_cast<float>(list.lifetime);
  list.path_fall = paths_fall(life, gravity_h2);
  const float* x = sorted.position.data();
  const float* skin = sorted.frame_skin.data();
  const int nt = list.pairs.size() < min_parallel_items(Work::Light) ? 1 : threads;
  auto by_skins_only = [&](const PairContact<D>& c) {  // in reach, but for the paths
    const float by_skins = c.reach + skin[c.a] + skin[c.b];
    return (row<D>(x, c.a) - row<D>(x, c.b)).squaredNorm() < by_skins * by_skins;
  };
  // Each pair's reach first: 0 in reach, 1 out of the skins' reach, 2 out of the paths' only
  // (kept by position through the partition below, for the parked pairs' index).
  enum : std::uint8_t { kInReach, kOutOfSkins, kOutOfPaths };
  std::vector<std::uint8_t> kind(list.group_begin[groups]);
  std::vector<std::uint32_t> path_parked(groups, 0), skin_parked(groups, 0);
  list.parks_by_paths = true;
  auto kind_of = [&](const PairContact<D>& c) {
    const float reach = parked_reach<D>(list, sorted, c.a, c.b, c.reach);
    if (c.normal_impulse > 0.0f || (row<D>(x, c.a) - row<D>(x, c.b)).squaredNorm() < reach * reach) return kInReach;
    return by_skins_only(c) ? kOutOfPaths : kOutOfSkins;
  };
  // kind_of for pairs e..e + 3 in lanes, each lane computing as kind_of does (parked_reach's
  // two cases both computed and one selected): the scalar loop's branches follow no pattern.
  const float* w = sorted.inverse_mass.data();
  const float* radius = sorted.radius.data();
  const float* motion = sorted.frame_motion.data();
  const Lanes zero = Lanes::all(0.0f), fall = Lanes::all(list.path_fall), path_margin = Lanes::all(kPathMargin);
  const PairContact<D>* const pairs = list.pairs.data();
  auto kinds_of_four = [=](std::uint32_t e, std::uint8_t* out) VERLETPP_ALWAYS_INLINE_LAMBDA {
    const PairContact<D>* c = pairs + e;
    const std::uint32_t a[4] = {c[0].a, c[1].a, c[2].a, c[3].a}, b[4] = {c[0].b, c[1].b, c[2].b, c[3].b};
    auto by_a = [&](const float* v) VERLETPP_ALWAYS_INLINE_LAMBDA { return lanes_of([&](int l) VERLETPP_ALWAYS_INLINE_LAMBDA { return v[a[l]]; }); };
    auto by_b = [&](const float* v) VERLETPP_ALWAYS_INLINE_LAMBDA { return lanes_of([&](int l) VERLETPP_ALWAYS_INLINE_LAMBDA { return v[b[l]]; }); };
    const int carrying = (lanes_of([&](int l) VERLETPP_ALWAYS_INLINE_LAMBDA { return c[l].normal_impulse; }) > zero).bits();
    if (carrying == 0xF) {  // a pile at rest: its contacts are in reach whatever their paths
      for (int l = 0; l < 4; ++l) out[l] = kInReach;
      return;
    }
    const Lanes reach = lanes_of([&](int l) VERLETPP_ALWAYS_INLINE_LAMBDA { return c[l].reach; });
    const Lanes skin_a = by_a(skin), skin_b = by_b(skin);
    const Lanes by_skins = skin_a + skin_b;
    const Lanes least = select((by_a(w) > zero) | (by_b(w) > zero), fall, zero) + path_margin * (by_a(radius) + by_b(radius));
    Lanes at_a[D], at_b[D], delta[D], closing[D];
    load_rows<D>(motion, a, at_a);
    load_rows<D>(motion, b, at_b);
    for (int k = 0; k < D; ++k) closing[k] = at_a[k] - at_b[k];
    const Lanes by_paths = Lanes::all(life) * sqrt(dot<D>(closing, closing)) + least;
    const Lanes in_reach = reach + select(least >= by_skins, by_skins, min(by_skins, by_paths));
    load_rows<D>(x, a, at_a);
    load_rows<D>(x, b, at_b);
    for (int k = 0; k < D; ++k) delta[k] = at_a[k] - at_b[k];
    const Lanes apart = dot<D>(delta, delta);
    const Lanes skins_reach = (reach + skin_a) + skin_b;
    const int in = carrying | (apart < in_reach * in_reach).bits();
    const int by_skins_in = (apart < skins_reach * skins_reach).bits();
    for (int l = 0; l < 4; ++l)
      out[l] = (in >> l & 1) ? kInReach : (by_skins_in >> l & 1) ? kOutOfPaths : kOutOfSkins;
  };
  parallel_for(static_cast<std::int64_t>(groups), nt, [&](std::int64_t g) {
    // Copies whose addresses never escape: a byte store may alias anything, so GCC reloaded
    // every pointer and constant reached through the closures after each four's kinds.
    const auto four_kinds = kinds_of_four;
    const bool starts_frame = new_frame;
    PairContact<D>* const group_pairs = list.pairs.data();
    std::uint8_t* const kinds = kind.data();
    auto start_frame = [=](std::uint32_t f) {
      if (starts_frame) group_pairs[f].approach = group_pairs[f].max_normal_impulse = 0.0f;
    };
    const std::uint32_t begin = list.group_begin[g], end = list.group_begin[g + 1];
    std::uint32_t e = begin;
    for (; e + 4 <= end; e += 4) {
      four_kinds(e, kinds + e);
      for (std::uint32_t f = e; f < e + 4; ++f) start_frame(f);
    }
    for (; e < end; ++e) {
      kinds[e] = kind_of(group_pairs[e]);
      start_frame(e);
    }
    std::uint32_t by_paths = 0, by_skins = 0;
    for (e = begin; e < end; ++e) {
      by_paths += kinds[e] == kOutOfPaths;
      by_skins += kinds[e] == kOutOfSkins;
    }
    path_parked[g] = by_paths;
    skin_parked[g] = by_skins;
  }, /*min_items=*/2);
  // The paths pay where they park more pairs than half the slots: the check then tests
  // every such slot's path each substep (frames 20-27 of scene_library.pile: 100k in 2D,
  // 0.2 pairs a slot, 4% slower with them; 10k in 2D, 0.77, 1.2x faster; 100k in 3D, 2.4,
  // 1.35x faster).
  const std::size_t n = sorted.radius.size();
  const std::size_t by_paths = std::accumulate(path_parked.begin(), path_parked.end(), std::size_t{0});
  list.parks_by_paths = by_paths > 0 && by_paths * kPathsPay >= n;
  if (!list.parks_by_paths && std::all_of(skin_parked.begin(), skin_parked.end(), [](std::uint32_t k) { return k == 0; })) {
    for (std::size_t g = 0; g < groups; ++g) list.group_awake_end[g] = list.group_begin[g + 1];  // nothing parks
    park_none_by_paths(list, sorted);
    return;
  }
  const bool parks_by_paths = list.parks_by_paths;
  auto visited = [parks_by_paths](std::uint8_t k) { return k == kInReach || (k == kOutOfPaths && !parks_by_paths); };
  parallel_for(static_cast<std::int64_t>(groups), nt, [&](std::int64_t g) {
    const std::uint32_t batched_for = list.batched_for(g);
    const std::uint32_t group_end = list.group_begin[g + 1];
    // Local pointers, for the byte stores' sake (as above).
    PairContact<D>* const group_pairs = list.pairs.data();
    std::uint8_t* const kinds = kind.data();
    // A kept list at rest is mostly parked as it was: its parked pairs already come last.
    const std::uint32_t split =
        static_cast<std::uint32_t>(std::find_if_not(kinds + list.group_begin[g], kinds + group_end, visited) - kinds);
    if (std::none_of(kinds + split, kinds + group_end, visited)) {
      list.group_awake_end[g] = split;
      if (split != group_end && split < batched_for) list.unbatch(g);
      return;
    }
    // The pairs before the first parked one stay where they are; from there, the visited
    // move up and the parked go behind them, both in order.
    thread_local std::vector<PairContact<D>> parked_scratch;
    thread_local std::vector<std::uint8_t> parked_kind_scratch;
    if (parked_scratch.size() < group_end - split) {
      parked_scratch.resize(group_end - split);
      parked_kind_scratch.resize(group_end - split);
    }
    PairContact<D>* const parked = parked_scratch.data();
    std::uint8_t* const parked_kind = parked_kind_scratch.data();
    std::uint32_t end = split, parked_count = 0;
    bool dropped = false;
    for (std::uint32_t e = split; e < group_end; ++e) {
      const std::uint8_t k = kinds[e];
      if (visited(k)) {
        group_pairs[end++] = group_pairs[e];
      } else {
        dropped |= e < batched_for;
        parked[parked_count] = group_pairs[e];
        parked_kind[parked_count++] = k;
      }
    }
    std::copy(parked, parked + parked_count, group_pairs + end);
    std::copy(parked_kind, parked_kind + parked_count, kinds + end);
    list.group_awake_end[g] = end;
    if (dropped) list.unbatch(g);
  }, /*min_items=*/2);
  // The parked pairs that the skins alone would visit: their slots' paths are checked, and
  // each slot's such pairs are indexed for when it strays (none: no path is checked).
  if (!list.parks_by_paths) {
    park_none_by_paths(list, sorted);
    return;
  }
  sorted.path_margin.assign(n, std::numeric_limits<float>::infinity());
  float* margin = sorted.path_margin.data();
  const float* r = sorted.radius.data();
  std::vector<std::uint32_t>& begin = list.path_parked_begin;
  begin.assign(n + 1, 0);
  auto parked_range = [&](std::int64_t g) { return std::make_pair(list.group_awake_end[g], list.group_begin[g + 1]); };
  auto for_each_path_parked = [&](auto&& visit) {
    for_each_group_by_parity(list, nt, parked_range, [&](std::pair<std::uint32_t, std::uint32_t> range) {
      for (std::uint32_t e = range.first; e < range.second; ++e)
        if (kind[e] == kOutOfPaths) visit(e, list.pairs[e]);
    });
  };
  for_each_path_parked([&](std::uint32_t, const PairContact<D>& c) {
    margin[c.a] = kPathMargin * r[c.a], margin[c.b] = kPathMargin * r[c.b];
    ++begin[c.a + 1], ++begin[c.b + 1];
  });
  for (std::size_t k = 0; k < n; ++k) begin[k + 1] += begin[k];
  list.path_parked.resize(begin[n]);
  std::vector<std::uint32_t> at(begin.begin(), begin.end() - 1);
  for_each_path_parked([&](std::uint32_t e, const PairContact<D>& c) {
    list.path_parked[at[c.a]++] = e;
    list.path_parked[at[c.b]++] = e;
  });
}

/// A pair's contact can hand one of its particles up to (1 + e) w_i / (w_a + w_b) of their
/// relative motion a substep (a head-on hit), and the particle keeps it for the rest of the
/// list's lifetime: each slot's collider skin grows by the most any of its pairs can hand
/// it, or a sphere resting near a wall, struck by a fast one, is driven past its skin into
/// the wall it has no contact with. (One hop: a push passed on down a row is not covered.)
/// The groups of one parity go to the threads at once, as in the pair passes (they share no
/// slot); the last group, which holds the sleepers' resting pairs, goes alone. Max is exact
/// (and a NaN push never gets in: std::max keeps the first), so the order does not matter.
template <int D>
void widen_collider_skins(const ContactList<D>& list, const float* d, const float* w, float substeps, std::size_t n,
                          float* collider_skin, int threads) {
  std::vector<float> handed(n, 0.0f);
  auto hand = [&](std::uint32_t begin, std::uint32_t end) {
    for (std::uint32_t e = begin; e < end; ++e) {
      const PairContact<D>& c = list.pairs[e];
      const float sum = w[c.a] + w[c.b];
      if (!(sum > 0.0f)) continue;
      const float push = substeps * (1.0f + c.restitution) * (row<D>(d, c.a) - row<D>(d, c.b)).norm() / sum;
      handed[c.a] = std::max(handed[c.a], push * w[c.a]);
      handed[c.b] = std::max(handed[c.b], push * w[c.b]);
    }
  };
  const int nt = list.pairs.size() < min_parallel_items(Work::Light) ? 1 : threads;
  const std::int64_t last = static_cast<std::int64_t>(list.group_begin.size()) - 2;
  // In list order on one thread (the parity order costs it 18% more); the last group runs to
  // the list's end.
  for_each_group_by_parity(list, nt, [&](std::int64_t g) {
    return std::make_pair(list.group_begin[g], g == last ? static_cast<std::uint32_t>(list.pairs.size()) : list.group_begin[g + 1]);
  }, [&](std::pair<std::uint32_t, std::uint32_t> range) { hand(range.first, range.second); });
  parallel_for(static_cast<std::int64_t>(n), threads, [&](std::int64_t k) { collider_skin[k] += handed[k]; });
}

/// Collider contacts of every slot within reach of its skin (and of a moving collider's sweep
/// this frame), as CSR by slot (colliders in the order they were added). Kinematic particles
/// ignore colliders.
template <int D>
void build_collider_contacts(ContactList<D>& list, const float* x, const float* r, const float* s, const float* w,
                             const std::size_t n, const std::vector<Collider<D>>& colliders,
                             const ColliderGrid<D>* grid, const Particles<D>& p, const ContactContext& context,
                             const CarriedImpulses<D>& carried, int threads) {
  list.collider_begin.assign(n + 1, 0);
  list.collider_contacts.clear();
  list.collider_slots.clear();
  list.column_collider_begin.clear();  // a grid build sets it after
  if (colliders.empty()) return;
  auto near = [&](std::size_t k, const Collider<D>& c) VERLETPP_ALWAYS_INLINE_LAMBDA {
    const float reach = r[k] + s[k] + c.sweep;  // a moving collider comes as far as it sweeps
    const Vec<D> at = row<D>(x, k);
    return may_touch<D>(c, at, reach) && distance<D>(c, at) < reach;
  };
  // Every collider near slot k, ascending: from the grid (bounds grown by their sweeps, so
  // the particle's own reach is enough), or all of them.
  auto each_near = [&](std::size_t k, auto&& visit) {
    if (grid && grid->active) {
      std::vector<std::uint32_t> scratch;  // allocates only for a query spanning several cells
      grid->for_each_near(Vec<D>(row<D>(x, k)), r[k] + s[k], scratch, [&](std::uint32_t index) {
        if (near(k, colliders[index])) visit(index);
      });
      return;
    }
    for (std::uint32_t index = 0; index < colliders.size(); ++index)
      if (near(k, colliders[index])) visit(index);
  };
  std::uint32_t* begin = list.collider_begin.data();
  constexpr std::uint32_t kept = ContactList<D>::kNearKept;
  list.near_colliders.resize(n * kept);
  std::uint32_t* kept_near = list.near_colliders.data();
  // Sleepers are held still: they need collider contacts only once woken (a new list).
  auto skips = [&](std::size_t k) { return w[k] <= 0.0f || p.asleep[list.rows[k]]; };
  // One more collider near slot k (counted in `found`), the first few kept by index.
  auto note_near = [&](std::size_t k, std::uint32_t& found, std::uint32_t index) {
    if (found < kept) kept_near[k * kept + found] = index;
    ++found;
  };
  if ((grid && grid->active) || colliders.size() > 32) {  // 32: the bits of a slot's mask below
    parallel_for(static_cast<std::int64_t>(n), threads, [&](std::int64_t k) {
      if (skips(k)) return;
      std::uint32_t found = 0;
      each_near(k, [&](std::uint32_t index) { note_near(k, found, index); });
      begin[k + 1] = found;
    });
  } else {
    // Few colliders, every one tested against every slot: a prefilter tests the bounds four
    // slots at a time in lanes, each lane as may_touch does it (NaN included), and near()
    // decides for the colliders that pass, in ascending order as each_near takes them.
    auto count_touching = [&](std::size_t k, std::uint32_t touching) {  // bit i: collider i may be near
      if (skips(k)) return;
      std::uint32_t found = 0;
      for (std::uint32_t index = 0; touching != 0; touching >>= 1, ++index)
        if ((touching & 1) && near(k, colliders[index])) note_near(k, found, index);
      begin[k + 1] = found;
    };
    const std::uint32_t every = colliders.size() == 32 ? ~0u : (1u << colliders.size()) - 1;
    parallel_for(static_cast<std::int64_t>((n + 3) / 4), threads, [&](std::int64_t four) {
      const std::size_t first = 4 * static_cast<std::size_t>(four), last = std::min(n, first + 4);
      if (last - first < 4) {
        for (std::size_t k = first; k < last; ++k) count_touching(k, every);
        return;
      }
      Lanes at[D];
      load_next_rows<D>(x + D * first, at);
      const Lanes particle_reach = Lanes::load(r + first) + Lanes::load(s + first);
      std::uint32_t touching[4] = {0, 0, 0, 0};
      for (std::uint32_t index = 0; index < colliders.size(); ++index) {
        const Collider<D>& c = colliders[index];
        const Lanes reach = particle_reach + Lanes::all(c.sweep);
        Mask outside = (at[0] < Lanes::all(c.bounds_min[0]) - reach) | (at[0] > Lanes::all(c.bounds_max[0]) + reach);
        for (int a = 1; a < D; ++a)
          outside = outside | (at[a] < Lanes::all(c.bounds_min[a]) - reach) | (at[a] > Lanes::all(c.bounds_max[a]) + reach);
        const int inside = outside.bits() ^ 0xF;
        for (int l = 0; l < 4; ++l) touching[l] |= static_cast<std::uint32_t>(inside >> l & 1) << index;
      }
      for (int l = 0; l < 4; ++l) count_touching(first + l, touching[l]);
    }, std::max<std::size_t>(8, min_parallel_items(Work::Light) / 4));  // fours of slots: small items
  }
  for (std::size_t k = 0; k < n; ++k) {
    if (begin[k + 1] > 0) list.collider_slots.push_back(static_cast<std::uint32_t>(k));
    begin[k + 1] += begin[k];
  }
  list.collider_contacts.resize(begin[n]);
  parallel_for(static_cast<std::int64_t>(n), threads, [&](std::int64_t k) {
    std::uint32_t at = begin[k];
    const std::uint32_t count = begin[k + 1] - at;
    if (count == 0) return;
    const std::uint32_t material = p.material[list.rows[k]];
    auto add = [&](std::uint32_t index) {
      ColliderContact<D>& c = list.collider_contacts[at++];
      c.collider = index;
      c.normal_impulse = c.max_normal_impulse = c.approach = 0.0f;
      c.tangent_impulse.setZero();
      const ContactMaterial& m = context.pair(material, colliders[index].material);
      c.friction = m.friction;
      c.restitution = m.restitution;
      carried.apply(list.rows[k], c);
    };
    // The count took the colliders near() took, as this does: the fill writes exactly the
    // slot's range.
    if (count <= kept)
      for (std::uint32_t j = 0; j < count; ++j) add(kept_near[k * kept + j]);
    else
      each_near(k, add);
    assert(at == begin[k + 1]);
  });
}

/// The pairs the search passed over as two sleepers' that now have a woken end, put back in
/// their columns where the search met them: the list is the one a search after the wake
/// would make (its pairs in its order), without that second search.
template <int D>
void put_back_woken_pairs(ContactList<D>& list, const Particles<D>& p, const ContactContext& context,
                          std::int64_t columns, int threads) {
  const std::uint32_t* rows = list.rows.data();
  parallel_for(columns, threads, [&](std::int64_t column) {
    const std::vector<std::array<std::uint32_t, 3>>& passed = list.asleep_scratch[column];
    auto woken = [&](const std::array<std::uint32_t, 3>& e) {
      return !(p.asleep[rows[e[0]]] && p.asleep[rows[e[1]]]) && may_collide<D>(p, rows[e[0]], rows[e[1]], context);
    };
    if (std::none_of(passed.begin(), passed.end(), woken)) return;
    std::vector<std::array<std::uint32_t, 2>>& out = list.scratch[column];
    std::vector<std::array<std::uint32_t, 2>> merged;
    merged.reserve(out.size() + passed.size());
    std::size_t taken = 0;
    for (const std::array<std::uint32_t, 3>& e : passed) {
      if (!woken(e)) continue;
      merged.insert(merged.end(), out.begin() + taken, out.begin() + e[2]);
      taken = e[2];
      merged.push_back({e[0], e[1]});
    }
    merged.insert(merged.end(), out.begin() + taken, out.end());
    out.swap(merged);
  }, /*min_items=*/2);
}

}  // namespace

template <int D>
void build_contact_list_grid(ContactList<D>& list, Grid<D>& grid, SortedParticles<D>& sorted,
                             const Particles<D>& p, const std::vector<Collider<D>>& colliders,
                             ColliderGrid<D>& collider_grid, const ContactContext& context, const ListReach& reach,
                             float requested_cell, int threads, const WakeTouched<D>& wake) {
  const std::size_t n = p.size();
  // The skins decide the cell size, and the grid decides the slot order.
  Skins<D> skins;
  // A list built with sleepers lacks their pairs with each other that carry nothing, and
  // their collider contacts: it is kept only while they sleep (a wake searches again). A
  // rebuild inside a frame gets no room to drift: something moved too fast for the last
  // list to last the frame, and the few substeps left would make it look still.
  list.lifetime = compute_skins<D>(p, n, reach.substeps, reach.gravity_h2, reach.max_radius,
                                   list.room_for_next_build(reach.same_frame), skins, threads);
  list.roomed = skins.keep;
  build_grid<D>(grid, p.position.data(), n, 2.0f * (reach.max_radius + skins.largest), requested_cell, threads);
  gather_frame_arrays<D>(p, skins, grid.sorted, sorted, threads);
  CarriedImpulses<D> carried;
  carried.collect(list, n, reach.same_frame, threads, &grid.sorted);

  // The grid's slot order becomes the list's; the grid keeps only its cells (the patch
  // searches them), and its next build refills `sorted`.
  list.rows.swap(grid.sorted);
  list.identity_order = false;
  list.keepable = skins.keep;
  list.mean_motion = skins.mean;
  list.kept_drift.setZero();
  list.largest_skin = skins.largest;
  list.clear_patch();
  const std::int64_t columns = grid.dims[0];
  if (list.scratch.size() < static_cast<std::size_t>(columns)) list.scratch.resize(columns);
  const bool may_wake = reach.any_asleep && wake;
  if (may_wake && list.asleep_scratch.size() < static_cast<std::size_t>(columns)) list.asleep_scratch.resize(columns);
  const float* x = sorted.position.data();
  const float* d = sorted.displacement.data();
  const float* r = sorted.radius.data();
  const float* s = sorted.skin.data();
  const float* w = sorted.inverse_mass.data();
  const std::uint32_t* rows = list.rows.data();
  const std::uint32_t slots = static_cast<std::uint32_t>(n);
  // A candidate's rows are scattered in memory: a world where no particle sleeps, none is
  // in an excluded pair and no filter tells pairs apart needs only the inverse masses,
  // which are in slot order.
  const bool plain = !reach.any_asleep && context.excluded_count == 0 && filters_pass_all(p);
  const int nt = n < min_parallel_items(Work::Heavy) ? 1 : threads;
  // Where few slots are awake, they alone search (on one thread: it pays while they search
  // fewer neighbourhoods than the threads' share of all).
  auto slot_asleep = [&](std::uint32_t k) { return p.asleep[rows[k]] != 0; };
  std::vector<std::uint32_t> awake;
  if (reach.any_asleep)
    for (std::uint32_t k = 0; k < n; ++k)
      if (!slot_asleep(k)) awake.push_back(k);
  const bool from_awake = reach.any_asleep && awake.size() * 4 * static_cast<std::size_t>(nt) <= n;
  auto keeps = [&](std::uint32_t i, std::uint32_t j) { return may_collide<D>(p, rows[i], rows[j], context); };
  // The forward search: each slot with the slots after it in its neighbourhood, the columns
  // on the threads. `passed_over` notes the pairs of two sleepers for a wake to put back.
  auto search_forward = [&](bool passed_over) {
    parallel_for(columns, nt, [&](std::int64_t column) {
      std::vector<std::array<std::uint32_t, 2>>& out = list.scratch[column];
      out.clear();
      if (passed_over) list.asleep_scratch[column].clear();
      auto add = [&](std::uint32_t i, std::uint32_t j) {
        if (plain) {
          if (!(w[i] + w[j] > 0.0f)) return;  // what may_collide tests of such a world
        } else {
          if (slot_asleep(i) && slot_asleep(j)) {  // carried below, or put back if woken
            if (passed_over) list.asleep_scratch[column].push_back({i, j, static_cast<std::uint32_t>(out.size())});
            return;
          }
          if (!keeps(i, j)) return;
        }
        out.push_back({i, j});
      };
      for_each_cell_in_column<D>(grid, column, [&](std::int64_t cell, const ForwardNeighbours<D>& ranges) {
        for (std::uint32_t i = grid.cell_begin[cell], end = grid.cell_begin[cell + 1]; i < end; ++i) {
          for_each_within<D>(x, r, s, slots, i, i + 1, ranges.range[0].end, add);
          for (int k = 1; k < ranges.count; ++k)
            for_each_within<D>(x, r, s, slots, i, ranges.range[k].begin, ranges.range[k].end, add);
        }
      });
    }, /*min_items=*/2);  // a column is a big item: the particle count decided the threads
  };
  if (from_awake)
    search_from_awake_slots<D>(list, grid, awake, slot_asleep, x, r, s, slots, keeps);
  else
    search_forward(may_wake);
  // A wake after the search from the awake slots searches forward again (it met no pair of
  // two sleepers to put back): the list a search after the wake makes, either way.
  if (may_wake && wake(list)) {
    if (from_awake)
      search_forward(false);
    else
      put_back_woken_pairs(list, p, context, columns, nt);
  }
  concatenate(list, static_cast<std::size_t>(columns), threads, [&](std::uint32_t i, std::uint32_t j) {
    PairContact<D> c = make_pair<D>(r, i, j, rows[i], rows[j], p, context);
    carried.apply(c.a, rows[c.b], c, reach.same_frame);
    return c;
  });
  if (skins.keep || skins.paths_may_park)
    park_out_of_reach(list, sorted, reach.gravity_h2, false, threads);
  else
    park_none_by_paths(list, sorted);
  carried.append_resting(list, p.asleep, reach.same_frame);
  if (!colliders.empty())
    widen_collider_skins<D>(list, d, w, static_cast<float>(list.lifetime), n, sorted.collider_skin.data(), threads);
  if (reach.collider_grid && collider_grid.stale) collider_grid.build(colliders);
  build_collider_contacts<D>(list, x, r, sorted.collider_skin.data(), sorted.inverse_mass.data(), n, colliders,
                             reach.collider_grid ? &collider_grid : nullptr, p, context, carried, threads);
  // collider_slots ascends, as the slots do.
  list.column_collider_begin.resize(columns + 1);
  for (std::int64_t column = 0; column <= columns; ++column)
    list.column_collider_begin[column] = static_cast<std::uint32_t>(
        std::lower_bound(list.collider_slots.begin(), list.collider_slots.end(), grid.column_begin(column)) -
        list.collider_slots.begin());
}

template <int D>
bool keep_contact_list(ContactList<D>& list, SortedParticles<D>& sorted, const Particles<D>& p,
                       const std::vector<Collider<D>>& colliders, const ListReach& reach, int threads) {
  const std::size_t n = p.size();
  if (!list.keepable || list.rows.size() != n) return false;  // a grid build sized the slot arrays for n
  const std::uint32_t* rows = list.rows.data();
  const float* origin = sorted.origin.data();
  // The common drift of the dynamic particles since the build: a pile that slides as one
  // keeps its pairs.
  const Vec<D> common = mean_over_dynamic<D>(p, n, threads, [&](std::size_t k) { return rows[k]; }, [&](std::size_t k) {
    return Vec<D>(row<D>(p.position.data(), rows[k]) - row<D>(origin, k));
  });
  // What this frame needs, as the build would predict it, without the room to drift.
  Skins<D> need;
  need.mean = mean_dynamic_displacement(p, n, threads);
  need.substeps = static_cast<float>(reach.substeps);
  need.fall = 0.5f * need.substeps * need.substeps * reach.gravity_h2;
  need.cap = std::numeric_limits<float>::infinity();
  // The check copies the motion into slot order as it goes: the slots are stale at a frame's
  // start, and a build that follows a failed check copies it again.
  const float* x = p.position.data();
  const float* d = p.displacement.data();
  const bool any_colliders = !colliders.empty();
  // Radius and mass are the build's, or the list's pairs and skins are not. A sleeper's slot
  // mass is the zero that holds it (World::hold_sleepers); any edit of its mass wakes it.
  auto changed = [&](std::size_t i, std::int64_t k) {
    const bool held = p.asleep[i] && sorted.inverse_mass[k] == 0.0f;
    return p.radius[i] != sorted.radius[k] || (p.inverse_mass[i] != sorted.inverse_mass[k] && !held);
  };
  auto one_short = [&](std::int64_t k) {
    const std::size_t i = rows[k];
    row<D>(sorted.position.data(), k) = row<D>(x, i);
    row<D>(sorted.frame_origin.data(), k) = row<D>(x, i);
    row<D>(sorted.displacement.data(), k) = row<D>(d, i);
    row<D>(sorted.frame_motion.data(), k) = row<D>(d, i);
    if (changed(i, k)) return true;
    const Vec<D> drift = row<D>(x, i) - row<D>(origin, k);
    sorted.frame_skin[k] = need.pair(p, i);
    if ((drift - common).norm() + sorted.frame_skin[k] > sorted.skin[k]) return true;
    return any_colliders && drift.norm() + need.collider(p, i) > sorted.collider_skin[k];
  };
  // one_short for slots k..k + 3 in lanes, each lane computing as one_short does.
  auto four_short = [&](std::int64_t k) {
    const std::uint32_t i[4] = {rows[k], rows[k + 1], rows[k + 2], rows[k + 3]};
    Lanes at[D], motion[D], drift[D], off[D];
    load_rows<D>(x, i, at);
    load_rows<D>(d, i, motion);
    store_next_rows<D>(sorted.position.data() + D * k, at);
    store_next_rows<D>(sorted.frame_origin.data() + D * k, at);
    store_next_rows<D>(sorted.displacement.data() + D * k, motion);
    store_next_rows<D>(sorted.frame_motion.data() + D * k, motion);
    for (int l = 0; l < 4; ++l)
      if (changed(i[l], k + l)) return true;
    const Lanes w = lanes_of([&](int l) VERLETPP_ALWAYS_INLINE_LAMBDA { return p.inverse_mass[i[l]]; });
    const Lanes r = lanes_of([&](int l) VERLETPP_ALWAYS_INLINE_LAMBDA { return p.radius[i[l]]; });
    const Mask kinematic = Lanes::all(0.0f) >= w;
    load_next_rows<D>(origin + D * k, drift);
    for (int c = 0; c < D; ++c) {
      drift[c] = at[c] - drift[c];
      off[c] = drift[c] - Lanes::all(common[c]);
    }
    // Skins::pair and Skins::collider, with no room.
    const Lanes moved = need.relative(motion), no_room = need.room(moved, r);
    const Lanes frame_skin = need.with_room(need.pair_needed(moved, r, kinematic), no_room);
    frame_skin.store(sorted.frame_skin.data() + k);
    if ((sqrt(dot<D>(off, off)) + frame_skin > Lanes::load(sorted.skin.data() + k)).bits()) return true;
    if (!any_colliders) return false;
    const Lanes distance = sqrt(dot<D>(drift, drift));
    const Lanes collider = need.collider_needed(motion, r, kinematic) + no_room;
    return (distance + collider > Lanes::load(sorted.collider_skin.data() + k)).bits() != 0;
  };
  // Four slots an item (the last item takes the rest one by one); once a slot falls short
  // the list is built again, so the items left have nothing to check.
  const std::int64_t fours = static_cast<std::int64_t>(n) / 4;
  std::atomic<bool> fell_short{false};
  parallel_for(fours + 1, threads, [&](std::int64_t item) {
    if (fell_short.load(std::memory_order_relaxed)) return;
    bool short_here = false;
    if (item < fours) {
      short_here = four_short(4 * item);
    } else {
      for (std::int64_t k = 4 * fours; k < static_cast<std::int64_t>(n) && !short_here; ++k) short_here = one_short(k);
    }
    if (short_here) fell_short.store(true, std::memory_order_relaxed);
  }, min_parallel_items(Work::Light) / 4);
  if (fell_short.load(std::memory_order_relaxed)) return false;
  // The impulses carry over where they are; restitution's notes start as a new frame's.
  for (ColliderContact<D>& c : list.collider_contacts) c.approach = c.max_normal_impulse = 0.0f;
  list.lifetime = reach.substeps;
  list.kept_since_build = true;
  park_out_of_reach(list, sorted, reach.gravity_h2, /*new_frame=*/true, threads);
  list.mean_motion = need.mean;
  list.kept_drift = common;
  list.clear_patch();
  return true;
}

template <int D>
void build_contact_list_brute_force(ContactList<D>& list, SortedParticles<D>& sorted, const Particles<D>& p,
                                    const std::vector<Collider<D>>& colliders, const ContactContext& context,
                                    const ListReach& reach) {
  const std::size_t n = p.size();
  CarriedImpulses<D> carried;
  carried.collect(list, n, reach.same_frame, 1);
  Skins<D> skins;
  list.lifetime = compute_skins<D>(p, n, reach.substeps, reach.gravity_h2, reach.max_radius, false, skins, 1);
  std::vector<float> skin(n), collider_skin(n);  // the reference: by row, kept simple
  for (std::size_t i = 0; i < n; ++i) skin[i] = skins.pair(p, i), collider_skin[i] = skins.collider(p, i);
  // What the patch measures, as for a grid build (slots are rows here).
  sorted.frame_origin = p.position;
  sorted.frame_skin = skin;
  sorted.frame_motion.clear();  // nothing is parked: no path is checked
  park_none_by_paths(list, sorted);
  list.mean_motion = skins.mean;
  list.kept_drift.setZero();
  list.largest_skin = skins.largest;
  list.clear_patch();
  list.rows.resize(n);
  for (std::size_t i = 0; i < n; ++i) list.rows[i] = static_cast<std::uint32_t>(i);
  list.identity_order = true;
  list.keepable = false;  // the reference searches every frame
  if (list.scratch.empty()) list.scratch.resize(1);
  std::vector<std::array<std::uint32_t, 2>>& out = list.scratch[0];
  out.clear();
  const float* x = p.position.data();
  const float* d = p.displacement.data();
  for (std::uint32_t i = 0; i < n; ++i)
    for (std::uint32_t j = i + 1; j < n; ++j) {
      const float within = p.radius[i] + p.radius[j] + skin[i] + skin[j];
      if ((row<D>(x, i) - row<D>(x, j)).squaredNorm() >= within * within) continue;
      if (!may_collide<D>(p, i, j, context)) continue;
      out.push_back({i, j});
    }
  concatenate(list, 1, 1, [&](std::uint32_t i, std::uint32_t j) {
    PairContact<D> c = make_pair<D>(p.radius.data(), i, j, i, j, p, context);
    carried.apply(i, j, c, reach.same_frame);
    return c;
  });
  if (!colliders.empty())
    widen_collider_skins<D>(list, d, p.inverse_mass.data(), static_cast<float>(list.lifetime), n, collider_skin.data(), 1);
  build_collider_contacts<D>(list, x, p.radius.data(), collider_skin.data(), p.inverse_mass.data(), n,
                             colliders, nullptr, p, context, carried, 1);
}

template <int D>
void keep_awake_first(ContactList<D>& list, const float* slot_inverse_mass, const std::uint8_t* asleep) {
  const std::size_t groups = list.group_begin.size() - 1;
  // Pairs already parked out of reach (park_out_of_reach) stay behind the rest; no parking
  // (empty) means every pair is in reach.
  if (list.group_awake_end.empty()) list.group_awake_end.assign(list.group_begin.begin() + 1, list.group_begin.end());
  // Local pointers and bounds: the stores below (pairs, and bytes, which may alias
  // anything) would make GCC reload them through `list` at every pair and slot.
  PairContact<D>* const pairs = list.pairs.data();
  std::vector<PairContact<D>> resting;
  for (std::size_t g = 0; g < groups; ++g) {
    // Stable, so the awake pairs are solved in the order they were found.
    const std::uint32_t batched_for = list.batched_for(g);
    bool dropped = false;
    std::uint32_t end = list.group_begin[g];
    const std::uint32_t awake_end = list.group_awake_end[g];
    resting.clear();
    for (std::uint32_t p = list.group_begin[g]; p < awake_end; ++p) {
      const PairContact<D>& c = pairs[p];
      if (slot_inverse_mass[c.a] + slot_inverse_mass[c.b] > 0.0f) {
        pairs[end++] = c;
      } else {
        resting.push_back(c);
        dropped |= p < batched_for;
      }
    }
    if (dropped) list.unbatch(g);
    std::copy(resting.begin(), resting.end(), pairs + end);
    list.group_awake_end[g] = end;
  }
  const std::uint32_t* const rows = list.rows.data();
  const std::uint32_t slots = static_cast<std::uint32_t>(list.rows.size());
  list.awake_slots.clear();
  list.awake_fours.assign((slots + 3) / 4, 0);
  std::uint8_t* const fours = list.awake_fours.data();
  for (std::uint32_t k = 0; k < slots; ++k)
    if (!asleep[rows[k]]) list.awake_slots.push_back(k), fours[k / 4] = 1;
}

template <int D>
std::vector<std::pair<std::int64_t, std::int64_t>> find_contacts_grid(const Particles<D>& particles,
                                                                      const Grid<D>& grid, const ContactContext& context) {
  const float* x = particles.position.data();
  const float* r = particles.radius.data();
  std::vector<std::pair<std::int64_t, std::int64_t>> pairs;
  for (std::int64_t column = 0; column < grid.dims[0]; ++column) {
    for_each_pair_in_column<D>(grid, column, [&](std::uint32_t i, std::uint32_t j) {
      const std::int64_t ri = grid.sorted[i], rj = grid.sorted[j];
      const float reach = r[ri] + r[rj];
      if ((row<D>(x, ri) - row<D>(x, rj)).squaredNorm() < reach * reach && may_collide<D>(particles, ri, rj, context))
        pairs.emplace_back(std::min(ri, rj), std::max(ri, rj));
    });
  }
  std::sort(pairs.begin(), pairs.end());
  return pairs;
}

template <int D>
std::vector<std::pair<std::int64_t, std::int64_t>> find_contacts_brute_force(const Particles<D>& particles,
                                                                             const ContactContext& context) {
  const float* x = particles.position.data();
  const float* r = particles.radius.data();
  std::vector<std::pair<std::int64_t, std::int64_t>> pairs;
  const std::int64_t n = static_cast<std::int64_t>(particles.size());
  for (std::int64_t i = 0; i < n; ++i)
    for (std::int64_t j = i + 1; j < n; ++j) {
      const float reach = r[i] + r[j];
      if ((row<D>(x, i) - row<D>(x, j)).squaredNorm() < reach * reach && may_collide<D>(particles, i, j, context))
        pairs.emplace_back(i, j);
    }
  return pairs;
}

#define VERLETPP_INSTANTIATE(D)                                                                              \
  template void build_contact_list_grid<D>(ContactList<D>&, Grid<D>&, SortedParticles<D>&, const Particles<D>&, \
                                           const std::vector<Collider<D>>&, ColliderGrid<D>&,                \
                                           const ContactContext&,                                            \
                                           const ListReach&, float, int, const WakeTouched<D>&);             \
  template bool keep_contact_list<D>(ContactList<D>&, SortedParticles<D>&, const Particles<D>&,               \
                                     const std::vector<Collider<D>>&, const ListReach&, int);                \
  template void build_contact_list_brute_force<D>(ContactList<D>&, SortedParticles<D>&, const Particles<D>&,                      \
                                                  const std::vector<Collider<D>>&, const ContactContext&,    \
                                                  const ListReach&);                                         \
  template void keep_awake_first<D>(ContactList<D>&, const float*, const std::uint8_t*);                     \
  template std::vector<std::pair<std::int64_t, std::int64_t>> find_contacts_grid<D>(                         \
      const Particles<D>&, const Grid<D>&, const ContactContext&);                                           \
  template std::vector<std::pair<std::int64_t, std::int64_t>> find_contacts_brute_force<D>(                  \
      const Particles<D>&, const ContactContext&);
VERLETPP_INSTANTIATE(2)
VERLETPP_INSTANTIATE(3)
#undef VERLETPP_INSTANTIATE

}  // namespace verletpp
