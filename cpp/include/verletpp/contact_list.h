#pragma once
/// The particle-particle contacts of a frame: candidate pairs found once per frame and the
/// impulses that persist across substeps and frames (warm starting).
#include <array>
#include <cstdint>
#include <vector>

#include "verletpp/math.h"

namespace verletpp {

/// One candidate pair: slots a, b in the frame's particle order (ContactList::rows), the
/// lower row first, so that the arithmetic is the same whichever broadphase found it.
/// Impulses are in displacement units times mass (impulse * h, kg m): applying one moves
/// side a's displacement by inverse_mass_a * impulse and side b's by the opposite.
template <int D> struct PairContact {
  std::uint32_t a, b;
  float normal_impulse;     // accumulated, >= 0, warm-started
  float max_normal_impulse; // this frame: did the pair touch (restitution applies only then)
  Vec<D> tangent_impulse;   // accumulated friction, |.| <= friction * normal_impulse
  float friction;
  float reach;              // radius_a + radius_b (a radius edit makes the next frame search again)
  float approach;           // relative normal displacement (a - b) when the pair first touched this frame
  float restitution;
};

/// A particle near a static collider: slot, collider index and this substep's impulses
/// (a static collider is solved exactly for its one particle, so it needs no warm start;
/// the accumulated impulse lets the relax pass take back what the push gave).
template <int D> struct ColliderContact {
  std::uint32_t collider;
  float normal_impulse;
  float max_normal_impulse;
  Vec<D> tangent_impulse;
  float approach;
  float friction, restitution;
};

/// One block of slots of the patch's check (contact_list_patch.cpp): the slots marked for
/// outrunning their skins, ascending, and the sum and count of the dynamic ones' offsets
/// from their frame origins.
template <int D> struct OutrunBlock {
  static constexpr std::int64_t kSlots = 1024;  // a multiple of four
  std::vector<std::uint32_t> marked;
  std::vector<std::uint32_t> strayed;  // within their skins, but off their paths
  Eigen::Matrix<double, D, 1> offset = Eigen::Matrix<double, D, 1>::Zero();
  std::int64_t dynamic = 0;
};

/// The list is built at the start of each frame from pairs whose gap is within the reach
/// of their motion this frame (skin), grouped by x column of grid cells: columns of one
/// parity share no particle, which is what lets two threads solve them at once and still
/// give the same bits (see solve_contacts.cpp).
template <int D> struct ContactList {
  std::vector<PairContact<D>> pairs;
  /// pairs of colour group g are [group_begin[g], group_begin[g + 1]); groups 0, 2, 4, ...
  /// are one parity, 1, 3, ... the other. Brute force has a single group.
  std::vector<std::uint32_t> group_begin;
  /// The passes solve [group_begin[g], group_awake_end[g]): after it come a group's pairs of
  /// two sleepers, kept only for the impulses they carry, and the pairs that cannot touch
  /// before the list's lifetime ends, which carry nothing (empty: every pair is solved).
  std::vector<std::uint32_t> group_awake_end;
  /// The slots the substeps copy in and out of slot order, ascending: a sleeper's motion
  /// does not change during a frame (empty: every slot). And a flag for each four of slots
  /// 4f..4f + 3 with an awake one: the integration passes over the others (empty: every four).
  std::vector<std::uint32_t> awake_slots;
  std::vector<std::uint8_t> awake_fours;
  /// Each pair's unit normal (b to a) this substep, taken from the positions after
  /// integration, before any impulse: every pass of the substep pushes along it and reads
  /// the gap along it, so a pair's square root is taken once a substep, not once a pass.
  /// Derived each substep (not state); only the pairs the passes visit are set.
  std::vector<Vec<D>> normals;
  /// Each dynamic slot's displacement when the substep's contacts began, before any impulse:
  /// what a pair's approach is measured with at its first push of a frame (restitution's).
  /// Derived each substep, like the normals.
  std::vector<float> start_motion;
  std::uint32_t awake_end(std::size_t g) const {
    return group_awake_end.empty() ? group_begin[g + 1] : group_awake_end[g];
  }
  /// The passes solve [group_begin[g], group_batched_end[g]) four pairs at a time: there
  /// the pairs come in batches of four that share no particle (form_batches, each frame
  /// before the substeps); the rest of [.., awake_end(g)) one at a time. The batches were
  /// formed for the visited pairs [group_begin[g], group_batched_for[g]): the partitions
  /// keep them while they take none of those out, as the order then stays (kUnbatched:
  /// a group to batch again; both empty: every group).
  static constexpr std::uint32_t kUnbatched = UINT32_MAX;
  std::vector<std::uint32_t> group_batched_end, group_batched_for;
  std::uint32_t batched_end(std::size_t g) const {
    return group_batched_end.empty() || group_batched_end[g] == kUnbatched ? group_begin[g] : group_batched_end[g];
  }
  std::uint32_t batched_for(std::size_t g) const { return group_batched_for.empty() ? 0 : group_batched_for[g]; }
  void unbatch(std::size_t g) {
    if (!group_batched_end.empty()) group_batched_end[g] = kUnbatched;
  }
  /// Collider contacts of slot k: collider_contacts[collider_begin[k] .. collider_begin[k + 1]).
  std::vector<ColliderContact<D>> collider_contacts;
  std::vector<std::uint32_t> collider_begin;
  /// The slots that have collider contacts, ascending: the collider passes visit only these
  /// (in a pile most slots touch no collider).
  std::vector<std::uint32_t> collider_slots;
  /// Where each x column's slots begin in collider_slots (one more entry than columns; the
  /// last is its size), for the passes whose collider work rides on the column groups' jobs
  /// (solve_contacts.cpp). Set by a grid build, whose groups are its columns; empty else.
  std::vector<std::uint32_t> column_collider_begin;
  /// slot -> particle row for this frame (the grid's order; identity for brute force).
  std::vector<std::uint32_t> rows;
  bool identity_order = false;
  /// How many substeps the skins cover: all the frame's, unless some particle moves too fast
  /// for that; the list is then rebuilt after `lifetime` substeps (the impulses carry over
  /// as across frames).
  int lifetime = 1;
  /// Gravity's fall over the lifetime, |g| h^2 L (L + 1) / 2: what the paths allow a pair
  /// for it (parked_reach).
  float path_fall = 0.0f;
  /// Whether pairs are parked by the paths at all (parked_reach, park_out_of_reach).
  bool parks_by_paths = false;
  /// The pairs that only the paths park, by slot (CSR: slot k's are
  /// path_parked[path_parked_begin[k] .. path_parked_begin[k + 1]), as pair indices): what a
  /// slot that strays from its path hands to the patch (empty: none).
  std::vector<std::uint32_t> path_parked_begin, path_parked;
  /// What the patch (patch_contact_list) measures the motion against: the dynamic
  /// particles' mean displacement when the list was built or kept this frame, the common
  /// drift from the build to that keep (zero after a build: the grid's cells hold the slots
  /// where the build found them) and the largest pair skin; and the dynamic particles' mean
  /// offset from their frame origins at the last two patches (`offsets` of them so far; one
  /// with nothing dynamic holds the last measurement).
  Vec<D> mean_motion = Vec<D>::Zero();
  Vec<D> kept_drift = Vec<D>::Zero();
  float largest_skin = 0.0f;
  Vec<D> last_offset = Vec<D>::Zero(), offset_before = Vec<D>::Zero();
  int offsets = 0;
  /// The patch: pairs [group_begin.back(), pairs.size()) that particles which outran their
  /// skins met after the search, solved one at a time after the groups; the slots that
  /// outran (searched again every substep until the next search), and the patch's pairs as
  /// (lower slot << 32 | higher slot), both ascending. A patched list is not kept.
  std::vector<std::uint32_t> patched_slots;
  std::vector<std::uint64_t> patched_pairs;
  std::uint32_t patch_begin() const { return group_begin.back(); }
  /// Scratch of the patch, kept for its capacity: the check's marks and offset sums by
  /// block, a flag per slot (zero between patches), and the pairs each chunk of the
  /// searched slots found lacking.
  std::vector<OutrunBlock<D>> patch_blocks;
  std::vector<std::uint8_t> patch_flags;
  std::vector<std::vector<std::array<std::uint32_t, 2>>> patch_found;
  /// A grid-built list of a world with no sleepers: a later frame may keep it while every
  /// particle stays within its skin (keep_contact_list). An edit of the world retires it, and
  /// so does a snapshot (mutable for that): a restored copy starts from a new search, and so
  /// must the original for the two to go on with the same bits.
  mutable bool keepable = false;
  /// Room to drift that does not pay: a list given room (`roomed`) that a later build
  /// replaces before any frame kept it is a miss, and after each miss in a row the frames'
  /// builds go without room twice as long (1, 3, 7, then 15 builds); a kept list clears the
  /// misses. A pour, which no list outlives, then lists only the pairs its frames need.
  /// Mutable: a snapshot forgets them as it retires `keepable`, for the same reason.
  static constexpr int kRoomMissesMax = 4;
  mutable int room_misses = 0, room_skips = 0;
  mutable bool roomed = false, kept_since_build = false;
  void forget_room() const { room_misses = room_skips = 0, roomed = kept_since_build = false; }
  /// At each build: counts the list it replaces, and whether a frame's build (not
  /// `same_frame`) may give room.
  bool room_for_next_build(bool same_frame) {
    if (roomed && kept_since_build) room_misses = 0;
    if (roomed && !kept_since_build) {
      room_misses = room_misses < kRoomMissesMax ? room_misses + 1 : kRoomMissesMax;
      room_skips = (1 << room_misses) - 1;
    }
    roomed = kept_since_build = false;
    if (same_frame) return false;
    if (room_skips == 0) return true;
    --room_skips;
    return false;
  }
  /// Per-column scratch of the build, kept for its capacity: the slots of each pair found
  /// (8 bytes a pair; the pairs themselves are made once, in place).
  std::vector<std::vector<std::array<std::uint32_t, 2>>> scratch;
  /// And the pairs of two sleepers it passed over, each with where in its column's scratch
  /// it would have gone: put back there for the islands the search wakes.
  std::vector<std::vector<std::array<std::uint32_t, 3>>> asleep_scratch;
  /// The colliders each slot found near it while counting, up to kNearKept a slot (a slot
  /// with more looks them up again while filling).
  static constexpr std::uint32_t kNearKept = 2;
  std::vector<std::uint32_t> near_colliders;

  /// A list in row order of only carried impulses (a restored or edited world's): the next
  /// frame's build reads it as the old list. `carried` pairs are by row, lower row as a.
  void carry(std::size_t row_count, std::vector<PairContact<D>> carried) {
    clear();
    rows.resize(row_count);
    for (std::size_t i = 0; i < row_count; ++i) rows[i] = static_cast<std::uint32_t>(i);
    identity_order = true;
    pairs = std::move(carried);
    group_begin = {0, static_cast<std::uint32_t>(pairs.size())};
  }

  void clear() {
    keepable = false;
    forget_room();
    pairs.clear();
    group_begin.assign(1, 0);
    group_awake_end.clear();
    group_batched_end.clear();
    group_batched_for.clear();
    awake_slots.clear();
    awake_fours.clear();
    collider_contacts.clear();
    collider_begin.clear();
    collider_slots.clear();
    column_collider_begin.clear();
    rows.clear();
    clear_patch();
  }
  void clear_patch() {
    patched_slots.clear();
    patched_pairs.clear();
    offsets = 0;
  }
};

}  // namespace verletpp
