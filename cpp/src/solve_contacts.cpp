// Stage 2b: the soft step for particle pairs and particle-collider contacts (Box2D v3's
// solver, in Verlet form).
//
// Why: a contact that pushes an overlap out in one go turns the push into speed (Verlet
// makes every position change a velocity), so a deep pile, whose bottom is squeezed every
// substep, boils; and a contact that forgets its impulse every substep cannot carry a
// stack 100 layers deep. Per substep, after integration:
//  - prepare: each pair's normal for the substep, from the positions after integration,
//    and the displacements then, before any impulse of the substep acts: a pair notes its
//    approach (restitution's) from them at its first push of the frame. Every pass of the
//    substep pushes along that normal and measures the gap along it (Box2D's fixed normal,
//    but fresh each substep); within one substep a pair turns too little for that to matter;
//  - warm start: apply each pair's accumulated impulse (the weight it carried last substep);
//  - solve: colliders, then pairs. A pair's soft constraint on the relative normal
//    displacement pushes an overlap out at `bias_rate` of its depth (speculatively, a gap
//    may close but not more); a collider pushes it out at once (rigid). Friction is
//    Coulomb on the accumulated impulse. These moves change position and displacement;
//  - (the constraints run here, stage 3), then the colliders' solve once more;
//  - relax: pairs, then colliders, the same without the push, on displacements only, so
//    the push moved the pair apart without leaving it the speed (Box2D's relax);
//  - restitution, in the frame's last substep: contacts that approached faster than the
//    threshold when they first pushed this frame get -e times that approach.
// A static collider is solved with the particle alone (infinite mass on the other side);
// its impulse starts at zero every substep, since one particle against a fixed surface is
// solved exactly in one pass. It comes first in the solve, so that the pairs above the
// bottom layer see it held, and last in the relax, so that the floor has the last word.
// Order and determinism: pairs are solved one after the other (Gauss-Seidel) inside a
// group (an x column of grid cells), and groups of one parity at once, as the grid stage
// always did: no two threads touch a particle and the order does not depend on threads.
#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstddef>

#include "contact.h"
#include "contact_solver.h"
#include "lanes.h"
#include "parallel.h"

namespace verletpp {
namespace {

enum class Pass { Solve, Relax, Restitution };

/// What the kernels read, by slot.
struct SlotArrays {
  float* x;
  float* d;
  const float* radius;
  const float* w;
  const std::uint32_t* rows;
  /// The displacements when the substep's contacts began (prepare_pairs), of the dynamic
  /// slots: a particle of zero inverse mass keeps its own all substep. Null where no
  /// material bounces (SoftContact::bounces).
  float* start_d;
};

/// The change of a contact's accumulated impulses for pass P, as one vector to add to side
/// a (and subtract from side b): `separation` is the gap now, `relative` side a's
/// displacement minus side b's, `inverse_sum` 1 / (w_a + w_b). Works on PairContact and
/// ColliderContact alike. `Rigid` contacts push an overlap out in one solve instead of
/// softly (the relax still takes the speed back): static colliders, where one particle
/// against a fixed surface cannot overshoot, and nothing should ever rest inside a wall.
template <int D, Pass P, bool Rigid, typename Contact>
inline Vec<D> impulse_change(Contact& c, float separation, const Vec<D>& n, const Vec<D>& relative,
                             float inverse_sum, const SoftContact& soft) {
  const float approach = relative.dot(n);
  float bias, mass_scale = 1.0f, impulse_scale = 0.0f;
  if constexpr (P == Pass::Solve) {
    // Position and displacement move together here, so the gap at the substep's start is fixed.
    const float start = separation - approach;
    if (start > 0.0f || Rigid) {
      bias = start;  // speculative: the gap may close, no more (rigid: and an overlap goes at once)
    } else {
      bias = std::max(soft.bias_rate * start, -soft.push_limit);
      mass_scale = soft.mass_scale;
      impulse_scale = soft.impulse_scale;
    }
  } else if constexpr (P == Pass::Relax) {
    bias = std::max(separation, 0.0f);
  } else {
    bias = c.restitution * c.approach;  // leave at -e times the approach (callers check bounces())
  }
  const float total = std::max(
      c.normal_impulse - (mass_scale * (approach + bias) * inverse_sum + impulse_scale * c.normal_impulse), 0.0f);
  Vec<D> change = (total - c.normal_impulse) * n;
  c.normal_impulse = total;
  // Any push marks the contact touched, the relax's speculative one (which slows an approach
  // before impact) too, so that restitution keeps the approach noted before it.
  if constexpr (P != Pass::Restitution) c.max_normal_impulse = std::max(c.max_normal_impulse, total);
  if constexpr (P != Pass::Restitution) {
    if (c.friction > 0.0f) {
      // Coulomb: cancel the sliding within friction times the normal impulse (the normal
      // change above does not touch the tangential motion).
      const Vec<D> slide = relative - approach * n;
      Vec<D> friction = c.tangent_impulse - slide * inverse_sum;
      // Compared squared: a contact that sticks (most of a pile) takes no square root.
      const float limit = c.friction * c.normal_impulse;
      const float length_squared = friction.squaredNorm();
      if (length_squared > limit * limit) friction *= limit / std::sqrt(length_squared);
      change += friction - c.tangent_impulse;
      c.tangent_impulse = friction;
    }
  }
  return change;
}

// Solve acts before this substep's motion (position and displacement together); relax and
// restitution change the motion to come (displacement only).
template <Pass P> constexpr bool moves_position = P == Pass::Solve;

/// Restitution applies to a contact that pushed this frame after approaching faster than
/// the threshold.
template <typename Contact> inline bool bounces(const Contact& c, const SoftContact& soft) {
  return c.approach <= -soft.restitution_threshold && c.max_normal_impulse != 0.0f && c.restitution != 0.0f;
}

/// Restitution's note, at a pair's first push of the frame: its approach along n with the
/// displacements the substep began with (a warm start pushes a pile's bottom layer at the
/// floor as fast as the pile's weight would; that is no approach).
template <int D> inline void note_approach(const SlotArrays& s, PairContact<D>& c, const Vec<D>& n) {
  if (c.restitution == 0.0f || s.start_d == nullptr) return;
  auto start = [&](std::uint32_t k) { return Vec<D>(row<D>(s.w[k] > 0.0f ? s.start_d : s.d, k)); };
  c.approach = (start(c.a) - start(c.b)).dot(n);
}

/// `n` is the pair's normal this substep (prepare_pairs).
template <int D, Pass P>
inline bool solve_pair(const SlotArrays& s, PairContact<D>& c, const Vec<D>& n, const SoftContact& soft) {
  if constexpr (P == Pass::Restitution)
    if (!bounces(c, soft)) return false;
  const float wa = s.w[c.a], wb = s.w[c.b];
  if (wa + wb <= 0.0f) return false;  // two sleepers (kinematic pairs never enter the list)
  auto xa = row<D>(s.x, c.a);
  auto xb = row<D>(s.x, c.b);
  auto da = row<D>(s.d, c.a);
  auto db = row<D>(s.d, c.b);
  const Vec<D> relative = da - db;
  const float separation = (xa - xb).dot(n) - c.reach;
  if (c.normal_impulse == 0.0f) {
    // Most of the list is pairs that are apart and carry nothing, and stay so: solve gives
    // such a pair nothing unless it overlaps now, relax unless it approaches faster than its
    // gap (exactly the cases where impulse_change's total stays zero).
    if constexpr (P == Pass::Solve)
      if (separation >= 0.0f) return false;
    if constexpr (P == Pass::Relax)
      if (relative.dot(n) + std::max(separation, 0.0f) >= 0.0f) return false;
  }
  const bool pushed_before = c.max_normal_impulse != 0.0f;
  const Vec<D> change = impulse_change<D, P, false>(c, separation, n, relative, 1.0f / (wa + wb), soft);
  if constexpr (P != Pass::Restitution)
    if (!pushed_before && c.max_normal_impulse != 0.0f) note_approach<D>(s, c, n);
  da += wa * change;
  db -= wb * change;
  if constexpr (moves_position<P>) {
    xa += wa * change;
    xb -= wb * change;
  }
  return separation < 0.0f;
}

/// body(k) for each slot whose motion a substep changes, on the threads: `slots` where given
/// (ascending), else the awake slots, else all `count` (none sleeps).
template <int D, typename Body>
void for_each_moving_slot(const ContactList<D>& list, std::size_t count, int threads, Work work, Body&& body,
                          const std::vector<std::uint32_t>* slots = nullptr) {
  if (!slots && !list.awake_slots.empty()) slots = &list.awake_slots;
  parallel_for(static_cast<std::int64_t>(slots ? slots->size() : count), threads, [&](std::int64_t j) {
    body(slots ? (*slots)[j] : static_cast<std::size_t>(j));
  }, work);
}

/// Every visited pair's normal for this substep (ContactList::normals), and the dynamic
/// slots' displacements before any impulse of the substep acts (ContactList::start_motion),
/// which a pair's first push reads for restitution (note_approach). Read-only on the
/// particles; a pair's normal depends on its own two particles only, so the pairs go in any
/// order.
template <int D>
void prepare_pairs(ContactList<D>& list, const SlotArrays& s, std::size_t slot_count,
                   const std::vector<Collider<D>>& colliders, int threads) {
  list.normals.resize(list.pairs.size());
  auto prepare = [&](const std::uint32_t begin, const std::uint32_t end) {
    std::uint32_t p = begin;
    // Four at a time (read-only on the particles: any four pairs will do), then one at a time.
    for (; p + 4 <= end; p += 4) {
      PairContact<D>* c = &list.pairs[p];
      const std::uint32_t a[4] = {c[0].a, c[1].a, c[2].a, c[3].a}, b[4] = {c[0].b, c[1].b, c[2].b, c[3].b};
      Lanes xa[D], xb[D], delta[D], n[D];
      load_rows<D>(s.x, a, xa);
      load_rows<D>(s.x, b, xb);
      for (int k = 0; k < D; ++k) delta[k] = xa[k] - xb[k];
      const Lanes distance = sqrt(dot<D>(delta, delta));
      const Lanes inverse = Lanes::all(1.0f) / distance;
      for (int k = 0; k < D; ++k) n[k] = delta[k] * inverse;
      store_next_rows<D>(list.normals[p].data(), n);
      const int coincident = (distance > Lanes::all(0.0f)).bits() ^ 0xF;
      if (coincident != 0)
        for (int l = 0; l < 4; ++l)
          if (coincident >> l & 1) list.normals[p + l] = coincident_direction<D>(s.rows[a[l]], s.rows[b[l]]);
    }
    for (; p < end; ++p) {
      PairContact<D>& c = list.pairs[p];
      const Vec<D> delta = row<D>(s.x, c.a) - row<D>(s.x, c.b);
      list.normals[p] = pair_normal<D>(delta, delta.norm(), s.rows[c.a], s.rows[c.b]);
    }
  };
  // The moving slots hold every dynamic particle (a sleeper's displacement is held at zero).
  if (s.start_d != nullptr)
    for_each_moving_slot(list, slot_count, threads, Work::Trivial, [&](std::size_t k) {
      row<D>(s.start_d, k) = row<D>(s.d, k);
    });
  parallel_for(static_cast<std::int64_t>(list.group_begin.size()) - 1, threads, [&](std::int64_t g) {
    prepare(list.group_begin[g], list.awake_end(g));
  }, /*min_items=*/2);  // a group is a column of cells: big items
  prepare(list.patch_begin(), static_cast<std::uint32_t>(list.pairs.size()));
  const std::uint32_t* begin = list.collider_begin.data();
  const std::uint32_t* slots = list.collider_slots.data();
  parallel_for(static_cast<std::int64_t>(list.collider_slots.size()), threads, [&](std::int64_t j) {
    const std::uint32_t k = slots[j];
    for (std::uint32_t e = begin[k]; e < begin[k + 1]; ++e) {
      ColliderContact<D>& c = list.collider_contacts[e];
      // A collider contact starts every substep from zero.
      c.normal_impulse = 0.0f;
      c.tangent_impulse.setZero();
      if (c.max_normal_impulse == 0.0f && c.restitution > 0.0f) {
        const Collider<D>& collider = colliders[c.collider];
        const Vec<D> at = row<D>(s.x, k);
        c.approach = (row<D>(s.d, k) - surface_motion<D>(collider, at)).dot(gradient<D>(collider, at));
      }
    }
  });
}

/// Continuous collision, slot k's part: if it moved further than its radius this substep,
/// it is swept from where it was along its displacement against its collider contacts
/// (sphere tracing the SDF grown by the radius; a grazing path that runs out of steps stops
/// where it is known clear) and put back where it first touches one; the contacts then see
/// it there, touching, with its whole approach speed, and stop it as they stop any landing.
/// One it touches already holds it if it moves in and lets it go if it moves out.
constexpr int kSweepSteps = 256;

template <int D>
inline void sweep_slot(std::int64_t k, std::uint32_t first_contact, std::uint32_t end_contact, const ContactList<D>& list,
                       const SlotArrays& s, const std::vector<Collider<D>>& colliders) {
  auto x = row<D>(s.x, k);
  const Vec<D> d = row<D>(s.d, k);
  const float r = s.radius[k];
  if (!(d.squaredNorm() > r * r)) return;
  const float length = d.norm();
  const Vec<D> start = Vec<D>(x) - d, direction = d / length;
  const float touch = 1e-3f * r;  // closer than this counts as touching
  float first = length;
  for (std::uint32_t e = first_contact; e < end_contact; ++e) {
    const Collider<D>& c = colliders[list.collider_contacts[e].collider];
    Vec<D> normal;
    if (sample<D>(c, start, &normal) - r <= touch) {
      if (normal.dot(direction) < 0.0f) first = 0.0f;
      continue;
    }
    float t = 0.0f;
    int step = 0;
    for (; step < kSweepSteps && t < first; ++step) {
      const float gap = distance<D>(c, Vec<D>(start + t * direction)) - r;
      if (gap <= touch) break;
      t += gap;
    }
    if (t < first && (step < kSweepSteps || t < length)) first = t;
  }
  if (first < length) x = start + first * direction;
}

template <int D> inline void warm_start_pair(const SlotArrays& s, PairContact<D>& c, const Vec<D>& n) {
  if (c.normal_impulse <= 0.0f || s.w[c.a] + s.w[c.b] <= 0.0f) return;
  auto xa = row<D>(s.x, c.a);
  auto xb = row<D>(s.x, c.b);
  c.tangent_impulse -= c.tangent_impulse.dot(n) * n;  // friction stays in the current tangent plane
  const Vec<D> impulse = c.normal_impulse * n + c.tangent_impulse;
  const float wa = s.w[c.a], wb = s.w[c.b];
  xa += wa * impulse;
  row<D>(s.d, c.a) += wa * impulse;
  xb -= wb * impulse;
  row<D>(s.d, c.b) -= wb * impulse;
}

/// Four pairs of a batch (form_batches: no particle in common), lane l being pair l: their
/// slots and what every pass reads of them. A pair's first eight words come in by one
/// transpose: a, b, normal_impulse, max_normal_impulse, tangent_impulse, friction, (2D) reach.
template <int D> struct PairLanes {
  static constexpr int kNormalImpulse = 2, kMostImpulse = 3, kTangentImpulse = 4, kFriction = 4 + D;
  std::uint32_t a[4], b[4];
  Lanes words[8];
  Lanes wa, wb;
  Lanes xa[D], xb[D], da[D], db[D], n[D];

  VERLETPP_ALWAYS_INLINE PairLanes(const SlotArrays& s, const PairContact<D>* c, const Vec<D>* normal) {
    static_assert(offsetof(PairContact<D>, normal_impulse) == 4 * kNormalImpulse &&
                      offsetof(PairContact<D>, max_normal_impulse) == 4 * kMostImpulse &&
                      offsetof(PairContact<D>, tangent_impulse) == 4 * kTangentImpulse &&
                      offsetof(PairContact<D>, friction) == 4 * kFriction &&
                      offsetof(PairContact<D>, reach) == 4 * kFriction + 4 && sizeof(PairContact<D>) >= 32,
                  "PairLanes reads PairContact's words by position");
    load_words(c, sizeof(PairContact<D>), words);
    for (int l = 0; l < 4; ++l) a[l] = c[l].a, b[l] = c[l].b;
    wa = lanes_of([&](int l) VERLETPP_ALWAYS_INLINE_LAMBDA { return s.w[a[l]]; });
    wb = lanes_of([&](int l) VERLETPP_ALWAYS_INLINE_LAMBDA { return s.w[b[l]]; });
    load_rows<D>(s.x, a, xa);
    load_rows<D>(s.x, b, xb);
    load_rows<D>(s.d, a, da);
    load_rows<D>(s.d, b, db);
    static_assert(sizeof(Vec<D>) == D * sizeof(float), "normals are packed rows");
    load_next_rows<D>(normal->data(), n);
  }

  Lanes normal_impulse() const { return words[kNormalImpulse]; }
  Lanes tangent_impulse(int k) const { return words[kTangentImpulse + k]; }
  Lanes friction() const { return words[kFriction]; }
  Lanes reach(const PairContact<D>* c) const {
    if constexpr (D == 2) return words[kFriction + 1];
    return lanes_of([&](int l) VERLETPP_ALWAYS_INLINE_LAMBDA { return c[l].reach; });
  }

  /// Moves side a by w_a * change and side b by -w_b * change in the lanes of `moved`:
  /// displacements, and positions too when `positions`.
  VERLETPP_ALWAYS_INLINE void apply(const SlotArrays& s, const Lanes (&change)[D], Mask moved, bool positions) const {
    Lanes out_a[D], out_b[D];
    for (int k = 0; k < D; ++k) {
      out_a[k] = select(moved, da[k] + wa * change[k], da[k]);
      out_b[k] = select(moved, db[k] - wb * change[k], db[k]);
    }
    store_rows<D>(s.d, a, out_a);
    store_rows<D>(s.d, b, out_b);
    if (!positions) return;
    for (int k = 0; k < D; ++k) {
      out_a[k] = select(moved, xa[k] + wa * change[k], xa[k]);
      out_b[k] = select(moved, xb[k] - wb * change[k], xb[k]);
    }
    store_rows<D>(s.x, a, out_a);
    store_rows<D>(s.x, b, out_b);
  }
};

/// warm_start_pair for a batch.
template <int D> VERLETPP_ALWAYS_INLINE void warm_start_batch(const SlotArrays& s, PairContact<D>* c, const Vec<D>* normal) {
  PairLanes<D> q(s, c, normal);
  const Lanes zero = Lanes::all(0.0f);
  const Mask pushes = (q.normal_impulse() > zero) & (q.wa + q.wb > zero);
  if (pushes.bits() == 0) return;
  Lanes tangent[D], impulse[D];
  for (int k = 0; k < D; ++k) tangent[k] = q.tangent_impulse(k);
  const Lanes along = dot<D>(tangent, q.n);
  for (int k = 0; k < D; ++k) {
    tangent[k] = tangent[k] - along * q.n[k];
    impulse[k] = q.normal_impulse() * q.n[k] + tangent[k];
  }
  q.apply(s, impulse, pushes, true);
  for (int k = 0; k < D; ++k) q.words[q.kTangentImpulse + k] = select(pushes, tangent[k], q.tangent_impulse(k));
  store_words<1, 2>(c, sizeof(PairContact<D>), q.words);
}

/// solve_pair (with impulse_change) for a batch, solve or relax: each lane as the scalar
/// code would do it. Returns how many of the four overlap.
template <int D, Pass P>
VERLETPP_ALWAYS_INLINE int solve_batch(const SlotArrays& s, PairContact<D>* c, const Vec<D>* normal, const SoftContact& soft) {
  static_assert(P != Pass::Restitution, "restitution visits few pairs, one at a time");
  PairLanes<D> q(s, c, normal);
  const Lanes zero = Lanes::all(0.0f);
  const Lanes reach = q.reach(c);
  Lanes gap[D], relative[D];
  for (int k = 0; k < D; ++k) gap[k] = q.xa[k] - q.xb[k], relative[k] = q.da[k] - q.db[k];
  const Lanes separation = dot<D>(gap, q.n) - reach;
  const Lanes approach = dot<D>(relative, q.n);
  // solve_pair's early returns: two sleepers, and a pair carrying nothing that stays so.
  const Mask idle = (q.normal_impulse() == zero) &
                    (P == Pass::Solve ? separation >= zero : approach + max(separation, zero) >= zero);
  const Mask solved = and_not(q.wa + q.wb > zero, idle);
  const int lanes = solved.bits();
  if (lanes == 0) return 0;
  const Lanes inverse_sum = Lanes::all(1.0f) / (q.wa + q.wb);
  Lanes bias, mass_scale = Lanes::all(1.0f), impulse_scale = zero;
  if constexpr (P == Pass::Solve) {
    const Lanes start = separation - approach;
    const Mask speculative = start > zero;
    bias = select(speculative, start, max(Lanes::all(soft.bias_rate) * start, Lanes::all(-soft.push_limit)));
    mass_scale = select(speculative, mass_scale, Lanes::all(soft.mass_scale));
    impulse_scale = select(speculative, zero, Lanes::all(soft.impulse_scale));
  } else {
    bias = max(separation, zero);
  }
  const Lanes old = q.normal_impulse();
  const Lanes total =
      max(old - (mass_scale * (approach + bias) * inverse_sum + impulse_scale * old), zero);
  Lanes change[D];
  for (int k = 0; k < D; ++k) change[k] = (total - old) * q.n[k];
  const Lanes friction = q.friction();
  const Mask rough = friction > zero;
  if (rough.bits() & lanes) {
    Lanes f[D];
    for (int k = 0; k < D; ++k) f[k] = q.tangent_impulse(k) - (relative[k] - approach * q.n[k]) * inverse_sum;
    const Lanes limit = friction * total;
    const Lanes length_squared = dot<D>(f, f);
    // Compared squared: a batch whose contacts all stick (most of a pile) takes no square root.
    const Mask slides = length_squared > limit * limit;
    if (slides.bits() & lanes) {
      const Lanes scale = limit / sqrt(length_squared);
      for (int k = 0; k < D; ++k) f[k] = select(slides, f[k] * scale, f[k]);
    }
    const Mask takes = rough & solved;
    for (int k = 0; k < D; ++k) {
      change[k] = select(rough, change[k] + (f[k] - q.tangent_impulse(k)), change[k]);
      q.words[q.kTangentImpulse + k] = select(takes, f[k], q.tangent_impulse(k));
    }
  }
  q.apply(s, change, solved, moves_position<P>);
  // Restitution's note at a pair's first push of the frame (note_approach): few pairs a pass.
  const int first_pushes = (solved & (q.words[q.kMostImpulse] == zero) & (total > zero)).bits();
  if (first_pushes != 0)
    for (int l = 0; l < 4; ++l)
      if (first_pushes >> l & 1) note_approach<D>(s, c[l], normal[l]);
  // The lanes solved take their new impulses, the others write back the bits they had.
  q.words[q.kMostImpulse] = select(solved, max(q.words[q.kMostImpulse], total), q.words[q.kMostImpulse]);
  q.words[q.kNormalImpulse] = select(solved, total, old);
  store_words<0, 2>(c, sizeof(PairContact<D>), q.words);
  return count_bits((separation < zero).bits() & lanes);
}

/// Whether four pairs are idle for pass P as solve_pair finds them: apart and carrying
/// nothing (solve), or apart and closing slower than their gaps (relax). Each lane tests
/// what the one-pair code tests, with its bits.
template <int D, Pass P>
VERLETPP_ALWAYS_INLINE bool idle_four(const SlotArrays& s, const PairContact<D>* c, const Vec<D>* normal) {
  const Lanes zero = Lanes::all(0.0f);
  if ((lanes_of([&](int l) VERLETPP_ALWAYS_INLINE_LAMBDA { return c[l].normal_impulse; }) == zero).bits() != 0xF)
    return false;
  const std::uint32_t a[4] = {c[0].a, c[1].a, c[2].a, c[3].a}, b[4] = {c[0].b, c[1].b, c[2].b, c[3].b};
  Lanes xa[D], xb[D], n[D], gap[D];
  load_rows<D>(s.x, a, xa);
  load_rows<D>(s.x, b, xb);
  load_next_rows<D>(normal->data(), n);
  for (int k = 0; k < D; ++k) gap[k] = xa[k] - xb[k];
  const Lanes separation =
      dot<D>(gap, n) - lanes_of([&](int l) VERLETPP_ALWAYS_INLINE_LAMBDA { return c[l].reach; });
  if constexpr (P == Pass::Solve) {
    return (separation >= zero).bits() == 0xF;
  } else {
    Lanes da[D], db[D], relative[D];
    load_rows<D>(s.d, a, da);
    load_rows<D>(s.d, b, db);
    for (int k = 0; k < D; ++k) relative[k] = da[k] - db[k];
    return (dot<D>(relative, n) + max(separation, zero) >= zero).bits() == 0xF;
  }
}

/// Pairs [begin, end) one at a time, in order. Most pairs outside the batches are apart and
/// carry nothing (in a pour, 9 in 10 of their visits: pile(10000, 2), frames 20-60), so four
/// at a time are first looked at in lanes and skipped when all four are idle. An idle pair
/// writes nothing, so the four found idle before the first is visited stay idle after it:
/// the same bits as visiting each.
template <int D, Pass P>
std::int64_t solve_pairs_in_order(const SlotArrays& s, PairContact<D>* c, const Vec<D>* normal, std::uint32_t begin,
                                  std::uint32_t end, const SoftContact& soft) {
  std::int64_t found = 0;
  std::uint32_t p = begin;
  if constexpr (P != Pass::Restitution)
    for (; p + 4 <= end; p += 4)
      if (!idle_four<D, P>(s, c + p, normal + p))
        for (std::uint32_t q = p; q < p + 4; ++q) found += solve_pair<D, P>(s, c[q], normal[q], soft);
  for (; p < end; ++p) found += solve_pair<D, P>(s, c[p], normal[p], soft);
  return found;
}

/// Pass P over slot k's collider contacts (each particle on its own: a collider's motion is
/// given, whatever touches it). Returns how many overlap.
template <int D, Pass P>
inline std::int64_t collide_slot(ContactList<D>& list, const SlotArrays& s, const std::vector<Collider<D>>& colliders,
                                 const SoftContact& soft, std::uint32_t k, bool sweep) {
  const std::uint32_t* begin = list.collider_begin.data();
  std::int64_t found = 0;
  if (s.w[k] <= 0.0f) return found;  // asleep
  if (sweep) sweep_slot<D>(k, begin[k], begin[k + 1], list, s, colliders);
  for (std::uint32_t e = begin[k]; e < begin[k + 1]; ++e) {
    ColliderContact<D>& c = list.collider_contacts[e];
    if constexpr (P == Pass::Restitution)
      if (!bounces(c, soft)) continue;
    auto x = row<D>(s.x, k);
    auto d = row<D>(s.d, k);
    const Collider<D>& collider = colliders[c.collider];
    const Vec<D> at = x;
    Vec<D> normal;
    const float separation = sample<D>(collider, at, &normal) - s.radius[k];
    const float w = s.w[k];
    // Relative to the surface: a moving collider's friction carries the particle along.
    const Vec<D> relative = d - surface_motion<D>(collider, at);
    const Vec<D> change = impulse_change<D, P, true>(c, separation, normal, relative, 1.0f / w, soft);
    d += w * change;
    if constexpr (moves_position<P>) x += w * change;
    found += separation < 0.0f;
  }
  return found;
}

/// Pass P over every particle's collider contacts.
template <int D, Pass P>
std::int64_t collider_pass(ContactList<D>& list, const SlotArrays& s, const std::vector<Collider<D>>& colliders,
                           const SoftContact& soft, int threads, bool sweep = false) {
  return parallel_count(static_cast<std::int64_t>(list.collider_slots.size()), threads, [&](std::int64_t j) {
    return collide_slot<D, P>(list, s, colliders, soft, list.collider_slots[j], sweep);
  });
}

/// Collider passes that ride on a pair pass's jobs, so that they cost no job and no serial
/// stretch of their own: the solve before the pairs (`before`, with the sweep where
/// `sweep`) and pass P after them (`after`). A grid list's group g touches only the slots of
/// columns g and g + 1, so the even groups' jobs, the first to touch a column, solve its
/// slots' collider contacts before their pairs, and the odd groups' jobs, the last, after
/// theirs (group 1's takes column 0 too: no odd group touches it). A collider contact reads
/// and writes its own slot only, so the bits are those of the passes run apart; the patch's
/// pairs, solved after every group, keep `after` off.
template <int D> struct RidingColliders {
  const std::vector<Collider<D>>& colliders;
  bool before, sweep, after;
  std::atomic<std::int64_t> found{0};  // the overlaps the solve before the pairs met

  /// Whether the list's groups are the grid's columns, which a rider needs.
  static bool fit(const ContactList<D>& list) {
    return !list.collider_slots.empty() && list.group_begin.size() > 2 &&
           list.column_collider_begin.size() == list.group_begin.size();
  }
  /// Pass Q over the collider contacts of the slots in columns [first, last).
  template <Pass Q>
  std::int64_t ride(ContactList<D>& list, const SlotArrays& s, const SoftContact& soft, std::int64_t first,
                    std::int64_t last, bool with_sweep) const {
    const std::int64_t columns = static_cast<std::int64_t>(list.column_collider_begin.size()) - 1;
    std::int64_t overlaps = 0;
    for (std::uint32_t j = list.column_collider_begin[first], end = list.column_collider_begin[std::min(last, columns)];
         j < end; ++j)
      overlaps += collide_slot<D, Q>(list, s, colliders, soft, list.collider_slots[j], with_sweep);
    return overlaps;
  }
};

/// Pass P over every pair, column groups of one parity at a time, and the collider passes
/// that ride on it (none where null).
template <int D, Pass P>
std::int64_t pair_pass(ContactList<D>& list, const SlotArrays& s, const SoftContact& soft, int threads,
                       RidingColliders<D>* riding = nullptr) {
  const std::int64_t groups = static_cast<std::int64_t>(list.group_begin.size()) - 1;
  std::int64_t contacts = 0;
  for (int parity = 0; parity < 2; ++parity) {
    contacts += parallel_count((groups - parity + 1) / 2, threads, [&](std::int64_t k) {
      const std::int64_t g = parity + 2 * k;
      if (riding && riding->before && parity == 0)
        riding->found.fetch_add(riding->template ride<Pass::Solve>(list, s, soft, g, g + 2, riding->sweep),
                                std::memory_order_relaxed);
      std::int64_t found = 0;
      std::uint32_t p = list.group_begin[g];
      if constexpr (P != Pass::Restitution)
        for (; p < list.batched_end(g); p += 4) found += solve_batch<D, P>(s, &list.pairs[p], &list.normals[p], soft);
      found += solve_pairs_in_order<D, P>(s, list.pairs.data(), list.normals.data(), p, list.awake_end(g), soft);
      if (riding && riding->after && parity == 1) riding->template ride<P>(list, s, soft, g == 1 ? 0 : g, g + 2, false);
      return found;
    }, /*min_items=*/2);
  }
  // The patch (pairs found after the search) last, one at a time: its pairs cross groups.
  return contacts + solve_pairs_in_order<D, P>(s, list.pairs.data(), list.normals.data(), list.patch_begin(),
                                               static_cast<std::uint32_t>(list.pairs.size()), soft);
}

template <int D> void warm_start_pairs(ContactList<D>& list, const SlotArrays& s, int threads) {
  const std::int64_t groups = static_cast<std::int64_t>(list.group_begin.size()) - 1;
  for (int parity = 0; parity < 2; ++parity)
    parallel_for((groups - parity + 1) / 2, threads, [&](std::int64_t k) {
      const std::int64_t g = parity + 2 * k;
      std::uint32_t p = list.group_begin[g];
      for (; p < list.batched_end(g); p += 4) warm_start_batch<D>(s, &list.pairs[p], &list.normals[p]);
      for (; p < list.awake_end(g); ++p) warm_start_pair<D>(s, list.pairs[p], list.normals[p]);
    }, /*min_items=*/2);
  for (std::uint32_t p = list.patch_begin(); p < list.pairs.size(); ++p) warm_start_pair<D>(s, list.pairs[p], list.normals[p]);
}

}  // namespace

/// Threads for a substep's contact passes and copies, by the slots they move: a pile that is
/// mostly asleep visits a few hundred pairs a pass, where jobs cost more than they share.
template <int D> int contact_threads(const ContactList<D>& list, std::size_t particles, int threads) {
  const std::size_t moving = list.awake_slots.empty() ? particles : list.awake_slots.size();
  return moving < min_parallel_items(Work::Heavy) ? 1 : threads;
}

template <int D>
ContactCounts solve_contacts(ContactList<D>& list, Particles<D>& p, SortedParticles<D>& sorted,
                             const std::vector<Collider<D>>& colliders, const SoftContact& soft, ContactPhase phase,
                             bool restitute, int threads, StageClock& clock) {
  ContactCounts counts;
  if (list.pairs.empty() && list.collider_contacts.empty()) {
    counts.pair_ms = clock.lap();
    return counts;
  }
  const int nt = contact_threads(list, p.size(), threads);
  if (soft.bounces) list.start_motion.resize(p.size() * D);
  float* start_d = soft.bounces ? list.start_motion.data() : nullptr;
  const SlotArrays s = list.identity_order
      ? SlotArrays{p.position.data(), p.displacement.data(), p.radius.data(), p.inverse_mass.data(), list.rows.data(),
                   start_d}
      : SlotArrays{sorted.position.data(), sorted.displacement.data(), sorted.radius.data(),
                   sorted.inverse_mass.data(), list.rows.data(), start_d};
  // A lap at each change between pair and collider passes; a list without collider contacts
  // has empty collider passes, which take no lap of their own.
  const bool colliding = !list.collider_slots.empty();
  auto pairs_done = [&] { counts.pair_ms += clock.lap(); };
  auto colliders_done = [&] {
    if (colliding) counts.collider_ms += clock.lap();
  };
  // On threads the collider passes ride on the pair passes' jobs (RidingColliders); their
  // time then counts to the pairs'.
  const bool rides = nt > 1 && RidingColliders<D>::fit(list);
  const bool rides_after = rides && list.patch_begin() == list.pairs.size();
  if (phase != ContactPhase::Relax) {
    prepare_pairs<D>(list, s, p.size(), colliders, nt);
    warm_start_pairs<D>(list, s, nt);
    if (colliding) pairs_done();
    if (rides) {
      RidingColliders<D> riding{colliders, /*before=*/true, soft.continuous, /*after=*/false};
      counts.pairs = pair_pass<D, Pass::Solve>(list, s, soft, nt, &riding);
      counts.colliders = riding.found.load(std::memory_order_relaxed);
    } else {
      counts.colliders = collider_pass<D, Pass::Solve>(list, s, colliders, soft, nt, soft.continuous);
      colliders_done();
      counts.pairs = pair_pass<D, Pass::Solve>(list, s, soft, nt);
    }
    pairs_done();
  }
  if (phase != ContactPhase::Solve) {
    if (phase == ContactPhase::Relax && colliding) pairs_done();  // the copy to slots after the constraints
    // The colliders again before relaxing: the constraints may have pulled a particle in,
    // and the pairs' solve may have taken back some of a warm start that the collider had
    // absorbed, lifting a bottom particle off the floor (a leaning stack of two on a slope
    // hopped at 0.02 m/s forever that way). This pass lowers the collider's impulse instead.
    // Then the colliders relax last.
    RidingColliders<D> riding{colliders, /*before=*/true, /*sweep=*/false, rides_after};
    if (!rides) {
      collider_pass<D, Pass::Solve>(list, s, colliders, soft, nt);
      colliders_done();
    }
    pair_pass<D, Pass::Relax>(list, s, soft, nt, rides ? &riding : nullptr);
    pairs_done();
    if (!rides_after) {
      collider_pass<D, Pass::Relax>(list, s, colliders, soft, nt);
      colliders_done();
    }
    if (restitute) {
      riding.before = false;
      pair_pass<D, Pass::Restitution>(list, s, soft, nt, rides_after ? &riding : nullptr);
      pairs_done();
      if (!rides_after) {
        collider_pass<D, Pass::Restitution>(list, s, colliders, soft, nt);
        colliders_done();
      }
    }
  }
  return counts;
}

template <int D>
void copy_motion(const ContactList<D>& list, Particles<D>& p, SortedParticles<D>& sorted, MotionCopy direction,
                 int threads, const std::vector<std::uint32_t>* slots) {
  float* by_row[2] = {p.position.data(), p.displacement.data()};
  float* by_slot[2] = {sorted.position.data(), sorted.displacement.data()};
  const int nt = contact_threads(list, p.size(), threads);
  for_each_moving_slot(list, list.rows.size(), nt, Work::Light, [&](std::size_t k) {
    const std::size_t i = list.rows[k];
    for (int field = 0; field < 2; ++field) {
      if (direction == MotionCopy::ToSlots)
        row<D>(by_slot[field], k) = row<D>(by_row[field], i);
      else
        row<D>(by_row[field], i) = row<D>(by_slot[field], k);
    }
  }, slots);
}

#define VERLETPP_INSTANTIATE(D)                                                                              \
  template ContactCounts solve_contacts<D>(ContactList<D>&, Particles<D>&, SortedParticles<D>&,             \
                                           const std::vector<Collider<D>>&, const SoftContact&, ContactPhase, \
                                           bool, int, StageClock&);                                                 \
  template void copy_motion<D>(const ContactList<D>&, Particles<D>&, SortedParticles<D>&, MotionCopy, int,            \
                               const std::vector<std::uint32_t>*);
VERLETPP_INSTANTIATE(2)
VERLETPP_INSTANTIATE(3)
#undef VERLETPP_INSTANTIATE

}  // namespace verletpp
