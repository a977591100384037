#pragma once
/// Area (2D) and volume (3D) constraints: soft blobs and balloons (the store;
/// cpp/src/volume_constraints.cpp adds, removes and solves them).
#include <cstdint>
#include <vector>

#include "verletpp/id_map.h"

namespace verletpp {

/// XPBD area (2D) or volume (3D) constraints: a closed boundary, a ring of edges (2 rows per
/// face) or a triangle mesh (3 rows per face), oriented counter-clockwise / outward, keeps
/// its enclosed measure at pressure * rest_volume. Soft blobs keep their body this way.
struct VolumeConstraints {
  /// Constraint k owns members[member_begin[k] .. member_begin[k + 1]) (particle rows, each
  /// once) and faces[face_begin[k] .. face_begin[k + 1]) (indices into its members, D per face).
  std::vector<std::int32_t> member_begin{0};
  std::vector<std::int32_t> members;
  std::vector<std::int32_t> face_begin{0};
  std::vector<std::int32_t> faces;
  std::vector<float> rest_volume;
  /// Target / rest: above 1 the body inflates.
  std::vector<float> pressure;
  /// Inverse stiffness in 1/(N m) (2D) or 1/N m^-2 (3D); 0 = incompressible.
  std::vector<float> compliance;
  std::vector<float> lambda;
  IdMap ids;
  /// Gradient scratch, D floats per member of the constraint being solved.
  std::vector<float> gradient;

  std::size_t size() const { return rest_volume.size(); }
  /// Keeps the rows with keep[row]; `dimension` is the number of members per face.
  void remove_rows(const std::vector<bool>& keep, int dimension);
  /// Follows a particle removal (remap: old row -> new row or -1); a boundary that lost a
  /// particle is open and goes.
  void follow_particles(const std::vector<std::int64_t>& remap, int dimension);

  /// Throws std::invalid_argument unless a snapshot's layout of this store is one add_* could
  /// have made (sizes, rows within `particles`, values in range).
  void check_snapshot_layout(std::size_t particles, int dimension) const;
  void check_snapshot_state(const VolumeConstraints&) const {}  // no state fields

  template <typename F, typename... S> static void layout_fields(F&& f, S&... s) {
    f(s.member_begin...), f(s.members...), f(s.face_begin...), f(s.faces...), f(s.rest_volume...);
    f(s.pressure...), f(s.compliance...), f(s.ids...);
  }
  template <typename F, typename... S> static void state_fields(F&&, S&...) {}
};

}  // namespace verletpp
