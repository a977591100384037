#pragma once
/// The world: particles, constraints and colliders, advanced one frame at a time.
#include <cstdint>
#include <utility>
#include <vector>

#include "verletpp/broadphase_grid.h"
#include "verletpp/collider_grid.h"
#include "verletpp/collider_motion.h"
#include "verletpp/colliders.h"
#include "verletpp/constraints.h"
#include "verletpp/contact_events.h"
#include "verletpp/contact_list.h"
#include "verletpp/material.h"
#include "verletpp/particles.h"
#include "verletpp/queries.h"
#include "verletpp/settings.h"
#include "verletpp/stats.h"

namespace verletpp {

struct ContactContext;  // the contact loops' view of materials and exclusions (cpp/src/stages.h)
template <int D> class ParticleIndex;  // the queries' grid over the particles (cpp/src/particle_index.h)
struct ListReach;       // how far a contact list reaches (cpp/src/contact_solver.h)

/// A distance constraint that broke during the last frame.
struct BrokenConstraint {
  std::int64_t id;
  float strain;  // |length - rest| / rest when it broke
};

template <int D> struct OutrunCheck;

/// Every add_* validates all of its input before changing anything: on error it throws
/// (std::invalid_argument, or std::out_of_range for unknown ids) and the world is unchanged.
template <int D> class World {
 public:
  static constexpr int dimension = D;

  explicit World(const WorldSettings& settings = WorldSettings{});

  const WorldSettings& settings() const { return settings_; }
  void set_settings(const WorldSettings& settings);

  /// Returns the new material's index; material 0 (no friction, no restitution) always exists.
  std::uint32_t add_material(const Material& material);
  /// Changes material `index` (checked as add_material; out of range: std::out_of_range).
  void set_material(std::size_t index, const Material& material);
  const std::vector<Material>& materials() const { return materials_; }

  /// Adds `count` particles. positions: count x D; velocities: count x D in m/s or null for
  /// rest (double, so that v = d / h read from a saved world gives back d bit for bit).
  /// inverse_masses: 0 = kinematic. Returns the id of the first (ids are consecutive).
  std::int64_t add_particles(std::size_t count, const float* positions, const float* radii,
                             const float* inverse_masses, const std::uint32_t* materials,
                             const double* velocities = nullptr);
  /// Removes particles and every constraint attached to them; other ids stay valid.
  void remove_particles(const std::int64_t* ids, std::size_t count);
  /// Row of a particle id; throws std::out_of_range naming `argument` for an unknown id.
  std::size_t particle_row(std::int64_t id, const char* argument = "id") const;
  /// The same for element `index` of an id array (the message says "argument[index]").
  std::size_t particle_row(std::int64_t id, const char* argument, std::size_t index) const;

  /// Velocities in m/s, count x D (derived from the per-substep displacement).
  void get_velocities(float* out) const;
  void set_velocities(const std::int64_t* ids, std::size_t count, const double* velocities);
  void set_collision_filter(const std::int64_t* ids, std::size_t count, const std::uint32_t* group,
                            const std::uint32_t* mask);
  /// Marks particles as bullets (1) or not (0): see Particles::bullet.
  void set_bullets(const std::int64_t* ids, std::size_t count, const std::uint8_t* bullet);

  /// Adds distance constraints (see DistanceConstraintBatch) and returns the first id (ids
  /// are consecutive).
  std::int64_t add_distance_constraints(const DistanceConstraintBatch& batch);

  /// Long-range attachments (see LongRangeAttachmentBatch, LongRangeAttachments); their
  /// paths name existing distance constraints. Returns the first id.
  std::int64_t add_long_range_attachments(const LongRangeAttachmentBatch& batch);

  /// Angle constraints (see AngleConstraintBatch, AngleConstraints). Returns the first id.
  std::int64_t add_angle_constraints(const AngleConstraintBatch& batch);

  /// Shape-matched groups (see ShapeGroupBatch). Removing a member shrinks its group.
  /// Returns the first id.
  std::int64_t add_shape_groups(const ShapeGroupBatch<D>& batch);

  /// An area (2D: faces are edges, 2 ids each, counter-clockwise) or volume (3D: triangles,
  /// 3 ids each, outward) constraint over a closed boundary. rest_volume null = the current
  /// measure. Returns its id.
  std::int64_t add_volume_constraint(std::size_t face_count, const std::int64_t* faces, float pressure,
                                     float compliance, const float* rest_volume = nullptr);
  /// Current area / volume enclosed by each volume constraint, in row order.
  std::vector<float> enclosed_volumes() const;

  /// Removes constraints by id (cutting a rope, releasing a body); other ids stay valid.
  /// Throws std::out_of_range for an unknown id before removing anything.
  void remove_distance_constraints(const std::int64_t* ids, std::size_t count);
  void remove_long_range_attachments(const std::int64_t* ids, std::size_t count);
  void remove_angle_constraints(const std::int64_t* ids, std::size_t count);
  void remove_shape_groups(const std::int64_t* ids, std::size_t count);
  void remove_volume_constraints(const std::int64_t* ids, std::size_t count);

  /// Pins particle ids[k] to targets[k] (count x D) with XPBD compliance; returns the first pin id.
  std::int64_t add_pins(std::size_t count, const std::int64_t* ids, const float* targets, const float* compliances);
  /// Moves pins to new targets (e.g. every frame, to drag particles).
  void set_pin_targets(const std::int64_t* pin_ids, std::size_t count, const float* targets);
  void remove_pins(const std::int64_t* pin_ids, std::size_t count);
  const Pins<D>& pins() const { return constraints_.pins; }

  /// Pairs of particle ids that never collide with each other (e.g. neighbours joined by a
  /// constraint), whatever their collision bits say (collision_exclusions.cpp).
  void exclude_collisions(const std::int64_t* a, const std::int64_t* b, std::size_t count);
  /// Lets pairs excluded by exclude_collisions collide again (others are ignored; a shape
  /// group's own exclusions go only with the group).
  void include_collisions(const std::int64_t* a, const std::int64_t* b, std::size_t count);
  /// Every pair that never collides, sorted keys (pair_key): the user's and the shape groups'.
  const std::vector<std::uint64_t>& excluded_pairs() const { return excluded_; }
  /// The pairs exclude_collisions made (what a saved scene lists besides its groups).
  const std::vector<std::uint64_t>& user_excluded_pairs() const { return user_excluded_; }

  /// Adds a static collider (validated, bounds computed) and returns its index.
  std::int64_t add_collider(const Collider<D>& collider);
  const std::vector<Collider<D>>& colliders() const { return colliders_; }
  /// Sets the occupancy of the nodes [lo, lo + shape) of sampled collider `index` (built from
  /// a mask) to `solid` (C order, 1 = solid) and re-computes the distances that change: dig a
  /// hole, add a block. The world is unchanged when it throws.
  void edit_sampled_collider(std::int64_t index, const std::array<std::int64_t, D>& lo,
                             const std::array<std::int64_t, D>& shape, const std::uint8_t* solid);

  /// Kinematic colliders (collider_motion.cpp). A velocity (m/s of the pivot, rad/s about it;
  /// 2D reads angular[2]) moves the collider every frame until changed; a target pose puts
  /// the pivot at `position` with `rotation` at the end of the next frame (then it stops,
  /// unless it has a velocity or a new target). Both wake the world while it moves.
  void set_collider_velocity(std::int64_t index, const Vec<D>& velocity, const Vec<3>& angular);
  void move_collider(std::int64_t index, const Vec<D>& position, const Mat<D>& rotation);
  /// Where the pivot (a point of the shape's own frame, by default the centre of its bounds)
  /// is, and the point of the shape's frame it is.
  void set_collider_pivot(std::int64_t index, const Vec<D>& pivot);
  /// Puts the pivot at `position` with `rotation` now, without moving through the space
  /// between (nothing it passes is pushed or carried: for setting a scene up).
  void set_collider_pose(std::int64_t index, const Vec<D>& position, const Mat<D>& rotation);
  const std::vector<ColliderMotion<D>>& collider_motions() const { return collider_motion_; }

  /// Spatial queries (queries.cpp), `count` of each, arrays row-major: particles containing
  /// each point; overlapping each ball of `radius` round each centre; overlapping each box
  /// [lo, hi]; the k nearest to each point by surface distance (|p - x| - r, ascending, ties
  /// by id; ids -1 and distance inf past the last particle); and each ray's first hit (or all hits) within
  /// max_distance (directions need not be unit), particles and colliders alike. Bad input
  /// throws std::invalid_argument naming the argument.
  QueryHits query_point(const float* points, std::size_t count, QueryFilter filter = {}) const;
  QueryHits query_radius(const float* centres, std::size_t count, float radius, QueryFilter filter = {}) const;
  QueryHits query_box(const float* lo, const float* hi, std::size_t count, QueryFilter filter = {}) const;
  void nearest(const float* points, std::size_t count, int k, std::int64_t* ids, float* distances,
               QueryFilter filter = {}) const;
  std::vector<RayHit<D>> raycast(const float* origins, const float* directions, std::size_t count,
                                 float max_distance, QueryFilter filter = {}) const;
  /// Every particle and collider each ray meets within max_distance (see RayHitList).
  RayHitList<D> raycast_all(const float* origins, const float* directions, std::size_t count, float max_distance,
                            QueryFilter filter = {}) const;

  /// Advances `frames` frames of length dt, each `substeps` substeps of the four stages.
  void step(float dt, int frames = 1);

  /// Game loops (world_game_loop.cpp). advance runs as many whole frames of dt as the time
  /// accumulated so far holds (this call's real_seconds added), at most max_frames (the rest
  /// of a stall is dropped, so a slow frame cannot snowball), and returns alpha in [0, 1): the
  /// time left over, in frames. For drawing between frames, interpolated_positions writes
  /// x_start + alpha (x_end - x_start) over the last frame advance ran (N x D; exactly x_start
  /// at 0 and x_end at 1) and interpolated_rotations each shape group's rotation as far (2D:
  /// angle the shorter way round; 3D: quaternion x y z w, normalised blend on the nearer
  /// sign). Before any such frame, or once particles or groups were added or removed, they
  /// give the current state. Bad values throw std::invalid_argument naming the argument.
  double advance(double real_seconds, double dt = 1.0 / 60.0, int max_frames = 5);
  /// advance's parts, for a caller that steps the frames itself: take_frames adds the time
  /// and returns the frames due (and keeps the rest), note_frame_start goes before the last
  /// of them, frame_fraction(dt) is alpha after them.
  int take_frames(double real_seconds, double dt, int max_frames);
  void note_frame_start();
  double frame_fraction(double dt) const;
  void interpolated_positions(float alpha, float* out) const;
  void interpolated_rotations(float alpha, float* out) const;

  /// Overlapping pairs (rows, a < b, sorted) at the current positions, without solving,
  /// found with the grid or by brute force; the two must agree.
  std::vector<std::pair<std::int64_t, std::int64_t>> find_contacts(Broadphase method);

  /// Contacts of the last update_contact_events(), which step() calls after every frame
  /// when settings().contact_events is on; began / ended compare with the update before.
  const ContactEvents<D>& contact_events() const { return events_; }
  void update_contact_events();

  /// The impulses the contact solver carries into the next frame (warm starting): one entry
  /// per touching particle pair, ids lower row first, as forces in N (impulse / h^2, so they
  /// survive a change of substep). Saved worlds carry them so that their future is the
  /// original's bit for bit.
  struct ContactImpulses {
    std::vector<std::int64_t> a, b;
    std::vector<double> normal;   // N, >= 0
    std::vector<double> tangent;  // N, D per pair (friction, side a's share)
  };
  ContactImpulses contact_impulses() const;
  /// Replaces the carried impulses (checked first: known ids, distinct, finite, normal >= 0).
  void set_contact_impulses(std::size_t count, const std::int64_t* a, const std::int64_t* b, const double* normal,
                            const double* tangent);

  /// Wakes every sleeping particle (see WorldSettings::sleep); every edit through the API but
  /// adding particles does it.
  void wake_all();
  /// Sleeping particles (rows) right now.
  std::size_t sleeping_count() const { return sleepers_; }
  /// Restores saved sleep state (particles().asleep and slow_time) for the given ids; kinematic
  /// particles cannot sleep. Call it last when rebuilding a world: every other edit wakes all.
  void set_sleep_state(const std::int64_t* ids, std::size_t count, const std::uint8_t* asleep, const float* slow_time);

  /// 64-bit FNV-1a over the bits of every position and displacement (which together give
  /// the previous position too) and of the sleep state.
  std::uint64_t state_hash() const;

  /// Snapshots (world_snapshot.cpp): the world as bytes, versioned and checksummed. A full
  /// snapshot holds everything the world's future depends on (layout: particles' fixed
  /// properties, constraints, colliders, materials, exclusions; state: motion, sleep,
  /// settings, carried contact impulses, contact events, constraint state); `state_only`
  /// leaves the layout out (a few tens of bytes per particle) and restores only into a world
  /// of the same layout. The restored world's future is the original's bit for bit.
  std::vector<std::uint8_t> snapshot(bool state_only = false) const;
  /// Replaces this world's state with the snapshot's, and its layout too when a full
  /// snapshot has another (same layout: arrays keep their memory, constraint tables are
  /// kept). Checks everything first: on error it throws std::invalid_argument and the world
  /// is unchanged. The thread count stays this world's.
  void restore(const std::uint8_t* bytes, std::size_t size);
  /// A hash of the layout section (what a state-only snapshot must match).
  std::uint64_t layout_fingerprint() const;

  const FrameStats& stats() const { return stats_; }
  /// Constraints that broke during the last frame, in the order they broke.
  const std::vector<BrokenConstraint>& broken_constraints() const { return broken_; }
  Particles<D>& particles() { return particles_; }
  const Particles<D>& particles() const { return particles_; }
  const DistanceConstraints& distance_constraints() const { return constraints_.distance; }
  const LongRangeAttachments& long_range_attachments() const { return constraints_.long_range; }
  const AngleConstraints& angle_constraints() const { return constraints_.angles; }
  const ShapeGroups<D>& shape_groups() const { return constraints_.shapes; }
  const VolumeConstraints& volume_constraints() const { return constraints_.volumes; }
  const Constraints<D>& constraints() const { return constraints_; }
  /// Substep length used by the last frame (or the one the next frame will assume).
  float substep_dt() const { return substep_dt_; }
  /// Fills particles().previous_position = position - displacement for readers (it is not
  /// kept up to date otherwise).
  void refresh_previous_positions();

 private:
  void step_frames(float dt, int frames);
  /// Substep s of the frame; `search_at` is the substep of the list's next search, which a
  /// patch that gives way to a search moves.
  void substep(float h, int s, int& search_at);
  /// The list for substep s on, before its integration: sleepers held and batches formed.
  /// Returns the substep of the next search.
  int search_contacts(float h, int s);
  // Where the frame's motion is current: contacts are solved in the list's slot order, the
  // constraints and everything outside a frame read rows, and integration runs where the
  // motion is, so that a substep without constraints copies nothing (world.cpp).
  enum class MotionAt : std::uint8_t { Rows, Slots, Both };
  void motion_to_rows();
  void motion_to_slots();
  /// constrained_slots_ for the list just searched.
  void find_constrained_slots();
  // Sleeping (sleeping.cpp): checks at the frame's start, sleepers held still during it,
  // timers and islands after it.
  void begin_sleep_frame();
  bool wake_touched_islands(int substeps);  // by the list's pairs; true if any woke
  bool wake_touched_by_search(const ContactList<D>& list);  // by a grid search's pairs
  template <typename EachPair> bool wake_islands_touched_by(int substeps, EachPair&& each_pair);
  void hold_sleepers();
  void release_sleepers();
  void end_sleep_frame(float dt);
  bool frozen() const;
  void compute_islands();
  // Kinematic colliders (collider_motion.cpp): the frame's motion, each substep's placement,
  // the pose it ends at; place_colliders puts every collider where its pose says, still.
  bool begin_collider_frame(float dt);
  void place_colliders_for_substep(int substep, int substeps);
  void end_collider_frame();
  void place_colliders();
  ColliderMotion<D>& collider_motion_at(std::int64_t index);
  std::uint64_t sleepers_checksum() const;
  /// Finds the candidate pairs for the coming frame (or substep: `substeps` = 1).
  /// `wake`: a grid search wakes the sleeping islands its pairs touch. Off for the build
  /// that follows a wake by a kept list's pairs: a search wakes once (what that build's
  /// pairs touch in turn wakes next frame, as before).
  void build_contact_list(float h, int substeps, bool same_frame, bool wake = true);
  /// Keeps the last frame's list for this frame when no particle has left its skin; false
  /// when the frame needs a new one.
  bool keep_contact_list(float h);
  /// Patches the list for the substep just integrated where speeds changed since it was
  /// built or kept (patch_contact_list; `checked`: integration ran `check`); false when it
  /// needs a new search instead.
  bool patch_contact_list(float h, const OutrunCheck<D>& check, bool checked);
  ListReach list_reach(float h, int substeps, bool same_frame) const;
  void rebuild_contact_materials();
  void remove_broken_constraints();
  /// Throws std::invalid_argument naming the first particle whose position or (with
  /// `velocities`) velocity is not finite or out of range: before a step, and before a
  /// query builds its grid from the positions.
  void require_finite_motion(bool velocities = true) const;
  /// The grid a query searches, over the positions as they are (refused if not finite).
  ParticleIndex<D> query_index(QueryFilter filter) const;
  /// excluded_ = the user's exclusions and every shape group's, after either changed.
  void rebuild_excluded();
  int thread_count() const;
  ContactContext contact_context(float h) const;
  // The snapshot's two field lists: f(field of each world...) for every field, in order.
  template <typename F, typename... Worlds> static void layout_fields(F&& f, Worlds&... w);
  template <typename F, typename... Worlds> static void state_fields(F&& f, Worlds&... w);
  void check_snapshot_layout() const;
  void check_snapshot_state(const World& state) const;

  WorldSettings settings_;
  Particles<D> particles_;
  Constraints<D> constraints_;
  std::vector<std::uint64_t> user_excluded_;  // sorted pair_keys from exclude_collisions
  std::vector<std::uint64_t> excluded_;       // sorted union with the shape groups' (derived)
  std::vector<Collider<D>> colliders_;
  std::vector<ColliderMotion<D>> collider_motion_;    // one per collider (state)
  std::vector<ColliderFrame<D>> collider_frames_;     // this frame's motion of each (derived)
  ColliderGrid<D> collider_grid_;                     // which colliders are near where (derived)
  std::vector<Material> materials_;
  std::vector<ContactMaterial> contact_materials_;  // materials_.size()^2, row-major
  Grid<D> grid_;
  SortedParticles<D> sorted_;
  ContactList<D> contacts_;
  MotionAt motion_at_ = MotionAt::Rows;  // Both only after the list's build (it copies)
  // The list's awake slots whose particles some constraint acts on, ascending: the only
  // motion the constraints need in rows, and change (derived at each search).
  std::vector<std::uint32_t> constrained_slots_;
  FrameStats stats_;
  std::vector<BrokenConstraint> broken_;
  ContactEvents<D> events_;
  float substep_dt_;
  float max_radius_ = 0.0f;
  std::size_t sleepers_ = 0;
  std::uint64_t sleepers_checksum_ = 0;
  std::vector<std::uint32_t> island_;  // row -> island root, from the last frame
  std::vector<std::pair<std::uint32_t, float>> stashed_inverse_mass_;
  // The game loop's (not physics state: snapshots and hashes leave it out). Adding or
  // removing particles or groups forgets the frame start: it would blend other rows.
  double accumulated_seconds_ = 0.0;
  std::vector<float> frame_start_positions_, frame_start_rotations_;
  void forget_frame_start() { frame_start_positions_.clear(), frame_start_rotations_.clear(); }
};

/// A snapshot's header, read without checking the rest: the dimension of its world and its
/// layout fingerprint (World::layout_fingerprint). Throws std::invalid_argument for bytes
/// that are not a snapshot.
std::uint32_t snapshot_dimension(const std::uint8_t* bytes, std::size_t size);
std::uint64_t snapshot_layout_fingerprint(const std::uint8_t* bytes, std::size_t size);

// Member functions are instantiated for D = 2 and 3 in the .cpp files that define them.
using World2 = World<2>;
using World3 = World<3>;

}  // namespace verletpp
