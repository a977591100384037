#pragma once
/// Angle constraints: joints, limits and bending (the store; cpp/src/angle_constraints.cpp
/// adds, removes and solves them).
#include <cstdint>
#include <vector>

#include "verletpp/coloured_order.h"
#include "verletpp/id_map.h"

namespace verletpp {

/// What World::add_angle_constraints takes: `count` angles at vertex b[k] between the arms
/// to a[k] and c[k] (particle ids). Optional arrays (null: the default for every row):
struct AngleConstraintBatch {
  std::size_t count = 0;
  const std::int64_t* a = nullptr;
  const std::int64_t* b = nullptr;
  const std::int64_t* c = nullptr;
  /// Radians, given together; null: the current angle, held.
  const float* min_angles = nullptr;
  const float* max_angles = nullptr;
  const float* compliances = nullptr;  ///< rad/(N m); null: 0 (rigid)
};

/// XPBD angle constraints at the vertex b between the arms b->a and b->c.
/// 2D: the signed angle from arm a to arm c, counter-clockwise positive, in (-pi, pi].
/// 3D: the unsigned angle in [0, pi] (bending; pi = straight).
/// The angle is kept inside [min_angle, max_angle]: equal limits hold one angle (a stiff
/// or bendable joint), a range is a joint limit that is free inside it. In 2D the range
/// is counter-clockwise from min to max and may wrap through pi.
struct AngleConstraints {
  std::vector<std::int32_t> a, b, c;
  std::vector<float> min_angle, max_angle;
  /// Inverse angular stiffness in rad/(N m); 0 = rigid.
  std::vector<float> compliance;
  std::vector<float> lambda;
  IdMap ids;
  ColouredOrder solve_order;

  std::size_t size() const { return a.size(); }
  void remove_rows(const std::vector<bool>& keep);
  /// Follows a particle removal (remap: old row -> new row or -1); rows that lost a particle go.
  void follow_particles(const std::vector<std::int64_t>& remap);

  /// Throws std::invalid_argument unless a snapshot's layout of this store is one add_* could
  /// have made (sizes, rows within `particles`, values in range).
  void check_snapshot_layout(std::size_t particles) const;
  void check_snapshot_state(const AngleConstraints&) const {}  // no state fields

  template <typename F, typename... S> static void layout_fields(F&& f, S&... s) {
    f(s.a...), f(s.b...), f(s.c...), f(s.min_angle...), f(s.max_angle...), f(s.compliance...), f(s.ids...);
  }
  template <typename F, typename... S> static void state_fields(F&&, S&...) {}
};

}  // namespace verletpp
