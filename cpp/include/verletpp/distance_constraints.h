#pragma once
/// Distance constraints: links, ropes and springs (the store; its
/// add, removal, solve and breaking are in cpp/src/distance_constraints.cpp).
#include <cstdint>
#include <vector>

#include "verletpp/coloured_order.h"
#include "verletpp/id_map.h"

namespace verletpp {

/// Time constant (s) of the tension average: one frame at 60 Hz.
inline constexpr float kTensionTimeConstant = 1.0f / 60.0f;

/// What World::add_distance_constraints takes: `count` constraints between particle ids
/// a[k] and b[k]. Every other array is optional (null: its default for every row), `count`
/// entries long: `world.add_distance_constraints({n, a, b})` adds rigid links at the
/// current distances.
struct DistanceConstraintBatch {
  std::size_t count = 0;
  const std::int64_t* a = nullptr;
  const std::int64_t* b = nullptr;
  const float* rest_lengths = nullptr;   ///< m; null: the current distances
  const float* compliances = nullptr;    ///< m/N; null: 0 (rigid)
  const float* break_strains = nullptr;  ///< null: 0 (never breaks by strain)
  const float* break_forces = nullptr;   ///< N; null: 0 (never breaks by force)
  const float* dampings = nullptr;       ///< 1/s; null: 0
  const std::uint8_t* tethers = nullptr; ///< 1: a rope link (see DistanceConstraints::tether); null: 0 (rigid)
};

/// XPBD distance constraints |x_a - x_b| = rest_length. Rows refer to particle rows.
struct DistanceConstraints {
  std::vector<std::int32_t> a, b;
  std::vector<float> rest_length;
  /// Inverse stiffness in m/N (0 = rigid), XPBD style: independent of substeps and iterations.
  std::vector<float> compliance;
  /// |length - rest| / rest above which the constraint breaks; 0 = never.
  std::vector<float> break_strain;
  /// Tension (N) above which the constraint breaks; 0 = never. A rigid link's strain is the
  /// solver's residual, not its load; its tension is the load (see `tension`).
  std::vector<float> break_force;
  /// Tension (N, > 0 pulling, < 0 pushing): each substep's XPBD multiplier summed over its
  /// iterations, over h^2, averaged over time with kTensionTimeConstant. It is the force the
  /// constraint transmits (a hanging chain's top link: the weight below it).
  std::vector<float> tension;
  /// Damping rate (1/s) of the relative speed along the constraint: a damped spring.
  std::vector<float> damping;
  /// 1 = a rope or tether: it resists stretching only and is slack when shorter than rest;
  /// 0 = rigid both ways. (Long-range attachments are their own type: long_range_attachments.h.)
  std::vector<std::uint8_t> tether;
  IdMap ids;
  ColouredOrder solve_order;

  /// The rows in solve order, packed with what a pass reads and the XPBD multiplier it
  /// accumulates, rebuilt with the colouring: a pass streams through it instead of
  /// gathering six arrays through the order.
  struct Packed {
    std::int32_t a, b;
    float rest_length, compliance;
    std::uint32_t tether;
    float lambda;
  };
  std::vector<Packed> packed;

  std::size_t size() const { return a.size(); }
  void remove_rows(const std::vector<bool>& keep);
  /// Follows a particle removal (remap: old row -> new row or -1); rows that lost an end go.
  void follow_particles(const std::vector<std::int64_t>& remap);

  /// What a snapshot saves: f(field of each store...) in a fixed order.
  /// Throws std::invalid_argument unless a snapshot's layout of this store is one add_* could
  /// have made (sizes, rows within `particles`, values in range).
  void check_snapshot_layout(std::size_t particles) const;
  /// The same for the state fields of `state`, read for this layout.
  void check_snapshot_state(const DistanceConstraints& state) const;

  template <typename F, typename... S> static void layout_fields(F&& f, S&... s) {
    f(s.a...), f(s.b...), f(s.rest_length...), f(s.compliance...), f(s.break_strain...), f(s.break_force...);
    f(s.damping...), f(s.tether...), f(s.ids...);
  }
  template <typename F, typename... S> static void state_fields(F&& f, S&... s) { f(s.tension...); }
};

}  // namespace verletpp
