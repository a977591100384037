#pragma once
// Stage 2: particle-particle contacts, as a list built once per frame (contact_list.cpp)
// and a soft, warm-started solve every substep (solve_contacts.cpp).
#include <cmath>
#include <cstdint>
#include <functional>
#include <utility>
#include <vector>

#include "contact.h"
#include "outrun_check.h"
#include "stage_clock.h"
#include "stages.h"
#include "verletpp/broadphase_grid.h"
#include "verletpp/collider_grid.h"
#include "verletpp/contact_list.h"
#include "verletpp/particles.h"

namespace verletpp {

/// How far ahead a list may reach: at most `substeps` substeps of motion (what is left of
/// the frame), gravity's pull over them, and the cap on a skin.
struct ListReach {
  int substeps = 1;
  float gravity_h2 = 0.0f;  // |g| h^2
  float max_radius = 0.0f;  // caps a skin (and so the cell size) at the largest radius
  bool same_frame = false;  // a rebuild inside a frame: keep the frame's restitution data
  bool collider_grid = true;  // WorldSettings::collider_grid
  bool any_asleep = false;    // the build leaves out what sleepers need only awake
};

/// Extra reach on top of the predicted motion, as a fraction of the radius: contacts
/// change speeds during the frame, and a pair just outside the list would overlap unseen.
constexpr float kSkinMargin = 0.1f;
/// How far a particle may stray from its path (parked_reach) before the patch searches it,
/// as a fraction of its radius.
constexpr float kPathMargin = 0.1f;

/// Gravity's fall over `lifetime` substeps (|g| h^2 as `gravity_h2`): what the paths allow a
/// pair for it.
inline float paths_fall(float lifetime, float gravity_h2) { return 0.5f * lifetime * (lifetime + 1.0f) * gravity_h2; }

/// The distance (centre to centre, from the frame origins) beyond which slots a < b's pair,
/// `reach` its radii's sum, cannot touch before the list's lifetime ends, unless a particle
/// outruns its frame skin or strays from its path (outrun_check.h). Two tests, the nearer
/// wins:
/// - the skins: each particle moves at most its frame skin from where the common motion
///   takes it;
/// - the paths: each stays within its margin of its own path (its frame displacement every
///   substep, and any part of gravity's fall if dynamic), so the pair closes by at most
///   `lifetime` times the difference of their displacements, the fall if either is dynamic
///   (their paths' falls may differ by all of it) and the two margins. In a pour the skins,
///   measured from the mean motion, count the fall of both particles of a resting pair; the
///   paths count none.
template <int D>
inline float parked_reach(const ContactList<D>& list, const SortedParticles<D>& sorted, std::uint32_t a,
                          std::uint32_t b, float reach) {
  const float by_skins = sorted.frame_skin[a] + sorted.frame_skin[b];
  if (!list.parks_by_paths) return reach + by_skins;
  const float* w = sorted.inverse_mass.data();
  const float least = (w[a] > 0.0f || w[b] > 0.0f ? list.path_fall : 0.0f) + kPathMargin * (sorted.radius[a] + sorted.radius[b]);
  if (by_skins <= least) return reach + by_skins;  // the paths allow no less (a pile at rest): no norm
  const Vec<D> closing = row<D>(sorted.frame_motion.data(), a) - row<D>(sorted.frame_motion.data(), b);
  const float by_paths = static_cast<float>(list.lifetime) * closing.norm() + least;
  return reach + std::min(by_skins, by_paths);
}

/// A new list entry for slots i, j (rows ri, rj), oriented lower row first; r is by slot.
/// It has pushed nothing yet, so it has no approach (a pair notes its approach at its first
/// push of a frame, solve_contacts.cpp).
template <int D>
inline PairContact<D> make_pair(const float* r, std::uint32_t i, std::uint32_t j, std::uint64_t ri, std::uint64_t rj,
                                const Particles<D>& p, const ContactContext& context) {
  if (ri > rj) {
    std::swap(i, j);
    std::swap(ri, rj);
  }
  PairContact<D> c;
  c.a = i;
  c.b = j;
  c.normal_impulse = 0.0f;
  c.max_normal_impulse = 0.0f;
  c.tangent_impulse.setZero();
  c.approach = 0.0f;
  const ContactMaterial& m = context.pair(p, ri, rj);
  c.friction = m.friction;
  c.restitution = m.restitution;
  c.reach = r[i] + r[j];
  return c;
}

/// Soft contact coefficients for one substep (Box2D v3's soft step, in displacement units):
/// an overlap is pushed out by `bias_rate` of its depth per substep (at most `push_limit`),
/// through a spring of `hertz` and damping ratio `damping_ratio`; the accumulated impulse is
/// softened by `mass_scale` and `impulse_scale`.
struct SoftContact {
  float bias_rate = 0.0f, mass_scale = 1.0f, impulse_scale = 0.0f;
  float push_limit = 0.0f;             // max_push_speed * h
  float restitution_threshold = 0.0f;  // restitution_threshold * h
  bool continuous = false;             // WorldSettings::continuous
  bool bounces = true;                 // some pair of materials has restitution

  static SoftContact make(float hertz, float damping_ratio, float h) {
    SoftContact soft;
    const float omega = 2.0f * 3.14159265358979f * hertz;
    const float a1 = 2.0f * damping_ratio + h * omega;
    const float a2 = h * omega * a1;
    const float a3 = 1.0f / (1.0f + a2);
    soft.bias_rate = h * omega / a1;
    soft.mass_scale = a2 * a3;
    soft.impulse_scale = a3;
    return soft;
  }
};

/// What wakes the sleeping islands that a grid build's search found touched: it reads the
/// pairs found (`scratch`, by slot) and `rows`, wakes islands in `particles`, and says whether
/// any woke. The build then goes on with them awake, as a second build would.
template <int D> using WakeTouched = std::function<bool(const ContactList<D>&)>;

/// Builds the frame's list: particle pairs and particle-collider contacts within reach, the
/// colliders found through `collider_grid` (which it rebuilds). With sleepers, `wake` (if
/// given) runs between the search and the pairs it makes.
template <int D>
void build_contact_list_grid(ContactList<D>& list, Grid<D>& grid, SortedParticles<D>& sorted,
                             const Particles<D>& particles, const std::vector<Collider<D>>& colliders,
                             ColliderGrid<D>& collider_grid, const ContactContext& context, const ListReach& reach,
                             float requested_cell, int threads, const WakeTouched<D>& wake = {});

/// Keeps a list built in an earlier frame for this one when every particle's drift since
/// that build, plus the motion this frame may add (the skins the build would give it now),
/// stays within the skin it was built with, and radii and masses are the same: no pair left
/// out can then touch. The common drift of the dynamic particles does not count, as a pair
/// closes only by what its two particles move apart from it (colliders are still and count
/// it). Returns false, the list unchanged, when the frame needs a new list; else the motion
/// is in slot order and restitution's notes are a new frame's, as after a build.
template <int D>
bool keep_contact_list(ContactList<D>& list, SortedParticles<D>& sorted, const Particles<D>& particles,
                       const std::vector<Collider<D>>& colliders, const ListReach& reach, int threads);

/// The patch's check for the coming substep of a list of `count` slots (outrun_check.h),
/// `held` dynamic particles held still: false when the list has no frame origins to measure
/// from (then nothing is patched).
template <int D>
bool prepare_outrun_check(ContactList<D>& list, const SortedParticles<D>& sorted, std::size_t count,
                          const Vec<D>& gravity_h2, std::int64_t held, OutrunCheck<D>& check);

/// The patch's check on positions and inverse masses by row, for a grid list whose motion
/// is in rows (a list with nothing in it leaves it there). Returns the slots marked.
template <int D>
std::int64_t check_outrun_by_rows(ContactList<D>& list, const OutrunCheck<D>& check, const float* x, const float* w,
                                  int threads);

/// Makes the list cover the substep just integrated where speeds changed since it was built
/// or kept, without a new search (contact_list_patch.cpp): the pairs it lacks go behind its
/// groups. `checked`: integration ran `check` on these positions; else this runs it. x, w and
/// r are by slot; `grid` is the list's (null for brute force's, which scans every slot).
/// Returns the pairs added, or -1 when so much outran the skins that a new search is the
/// cheaper way.
template <int D>
std::int64_t patch_contact_list(ContactList<D>& list, SortedParticles<D>& sorted, const Grid<D>* grid,
                                const Particles<D>& particles, const ContactContext& context, const float* x,
                                const float* w, const float* r, float max_radius,
                                const OutrunCheck<D>& check, bool checked, int threads);

template <int D>
void build_contact_list_brute_force(ContactList<D>& list, SortedParticles<D>& sorted, const Particles<D>& particles,
                                    const std::vector<Collider<D>>& colliders, const ContactContext& context,
                                    const ListReach& reach);

/// Moves each group's pairs of two sleepers (zero inverse masses, by slot) behind its
/// others in reach (those parked out of reach stay last), where the passes do not visit
/// them (`ContactList::group_awake_end`), and lists
/// the slots not `asleep` (by row) for the substeps' copies (`ContactList::awake_slots`).
template <int D>
void keep_awake_first(ContactList<D>& list, const float* slot_inverse_mass, const std::uint8_t* asleep);

/// Orders each group's visited pairs for the passes (ContactList::group_batched_end): after
/// every change of the list's order, before the substeps (contact_batches.cpp).
template <int D> void form_batches(ContactList<D>& list, int threads);

/// Which passes of a substep's contact solve to run: the first half (warm start, solve)
/// comes before the constraints, the second (relax, and restitution in the frame's last
/// substep) after them; `Whole` runs both when there are no constraints in between.
enum class ContactPhase { Solve, Relax, Whole };

struct ContactCounts {
  std::int64_t pairs = 0, colliders = 0;
  double pair_ms = 0.0, collider_ms = 0.0;  // the time, the pair passes' and the collider passes'
};

/// Copies the frame's motion (positions and displacements) into the list's slot order, or
/// back to rows, for a list in grid order: the awake slots only, since a sleeper's motion
/// does not change during a frame, or only `slots` (ascending) where given (solve_contacts.cpp).
enum class MotionCopy { ToSlots, ToRows };
template <int D>
void copy_motion(const ContactList<D>& list, Particles<D>& particles, SortedParticles<D>& sorted,
                 MotionCopy direction, int threads, const std::vector<std::uint32_t>* slots = nullptr);

/// Returns the overlapping pairs and particle-collider contacts the solve pass met, and the
/// time since `clock`'s last lap split between the pair passes and the collider passes. The
/// motion is read and written in slot order: `sorted`'s (copy_motion to slots first), or the
/// particles' own for a list in row order.
template <int D>
ContactCounts solve_contacts(ContactList<D>& list, Particles<D>& particles, SortedParticles<D>& sorted,
                             const std::vector<Collider<D>>& colliders, const SoftContact& soft, ContactPhase phase,
                             bool restitute, int threads, StageClock& clock);

}  // namespace verletpp
