#pragma once
/// Shape-matched groups: rigid and soft bodies made of spheres (the store;
/// cpp/src/shape_groups.cpp adds, removes, fits and solves them).
#include <cstdint>
#include <vector>

#include "verletpp/id_map.h"
#include "verletpp/particles.h"

namespace verletpp {

/// What World::add_shape_groups takes: `count` groups, group g being the next sizes[g]
/// particle ids of `ids`. Optional arrays (null: the default for every group):
template <int D> struct ShapeGroupBatch {
  std::size_t count = 0;
  const std::int64_t* sizes = nullptr;
  const std::int64_t* ids = nullptr;
  const float* stiffnesses = nullptr;  ///< in [0, 1] per group; null: 1 (rigid)
  /// D per member, about the group's centre of mass: a saved group's rest shape; null: the
  /// current positions are the rest shape.
  const float* rest_offsets = nullptr;
  /// Per group (2D: an angle; 3D: a unit quaternion x, y, z, w), with rest_offsets only: the
  /// saved fit's warm start; null: fitted now.
  const float* rotations = nullptr;
  /// Per group: 0 stops members that touch at rest (gaps within 10% of their radii, in the
  /// rest shape) from colliding with each other while the group exists; null: all collide.
  const std::uint8_t* collide_within = nullptr;
};

/// Shape matching (Mueller et al. 2005, "Meshless deformations based on shape matching"):
/// each group pulls its members toward their rest shape moved by the best-fit rigid motion
/// of the current positions. With stiffness 1 a group is a rigid body made of spheres; it
/// rotates through contacts alone, without angular state per particle.
template <int D> struct ShapeGroups {
  /// Group g owns members[member_begin[g] .. member_begin[g + 1]) (particle rows).
  std::vector<std::int32_t> member_begin{0};
  std::vector<std::int32_t> members;
  /// Per member: rest position minus the group's rest centre of mass (D floats).
  std::vector<float> rest_offset;
  /// Per group: fraction of the way to the goal shape per substep, in [0, 1].
  std::vector<float> stiffness;
  /// Per group: the last best-fit rotation, which warm-starts the next fit and tells the
  /// user the body's pose. 2D: the angle (1 float). 3D: a unit quaternion (x, y, z, w).
  std::vector<float> rotation;
  /// Per group: the current centre of mass (D floats), refreshed by every fit.
  std::vector<float> center;
  /// Group g's collision exclusions: exclusions[exclusion_begin[g] .. exclusion_begin[g + 1])
  /// are the id pairs (min id << 32 | max id, sorted) of its members that touch at rest, when
  /// it was added without collide_within. They are the group's: releasing it frees them and
  /// nothing else (the world's exclusion list is the union of these and the user's).
  std::vector<std::int32_t> exclusion_begin{0};
  std::vector<std::uint64_t> exclusions;
  IdMap ids;

  static constexpr int rotation_width = D == 2 ? 1 : 4;
  std::size_t size() const { return stiffness.size(); }
  /// Keeps the groups with keep[g] and, inside them, the members with member_keep[m] >= 0.
  void remove_rows(const std::vector<bool>& keep, std::vector<std::int64_t> member_keep);
  /// Follows a particle removal (remap: old row -> new row or -1): a group loses only the
  /// removed members (a rigid body is chipped, not destroyed) and its rest offsets are
  /// re-centred on what remains; with no dynamic member left it goes.
  void follow_particles(const std::vector<std::int64_t>& remap, const Particles<D>& particles);

  /// Throws std::invalid_argument unless a snapshot's layout of this store is one add_* could
  /// have made (sizes, rows within `particles`, values in range).
  void check_snapshot_layout(std::size_t particles) const;
  /// The same for the state fields of `state`, read for this layout.
  void check_snapshot_state(const ShapeGroups& state) const;

  template <typename F, typename... S> static void layout_fields(F&& f, S&... s) {
    f(s.member_begin...), f(s.members...), f(s.rest_offset...), f(s.stiffness...), f(s.ids...);
    f(s.exclusion_begin...), f(s.exclusions...);
  }
  template <typename F, typename... S> static void state_fields(F&& f, S&... s) { f(s.rotation...), f(s.center...); }
};

}  // namespace verletpp
