#pragma once
/// Particle state as structure-of-arrays.
#include <cstdint>
#include <vector>

#include "verletpp/id_map.h"

namespace verletpp {

/// Every array has one entry per particle (D entries for vectors, row-major), so
/// Python sees (N, D) float32 arrays without a copy.
///
/// Velocity lives in `displacement`, the per-substep motion x - x_prev, instead of being
/// recovered from x - x_prev each substep: far from the origin the difference of two
/// large floats loses the tiny gravity increment g h^2 (6e-5 m float spacing at 1 km
/// against 4e-5 m per substep at 480 Hz). Every positional correction updates both x and
/// displacement, which is exactly what Verlet does implicitly with x_prev held fixed.
/// `previous_position` = x - displacement is not state: World::refresh_previous_positions()
/// fills it for readers (the Python view does so each time it is asked for); otherwise it
/// may be stale or empty, which saves D floats per particle and a pass per frame.
template <int D> struct Particles {
  std::vector<float> position;
  std::vector<float> displacement;
  std::vector<float> previous_position;
  std::vector<float> radius;
  /// 0 marks a kinematic particle: it moves by its own displacement, ignores gravity and
  /// is never pushed by contacts or constraints.
  std::vector<float> inverse_mass;
  std::vector<std::uint32_t> material;
  /// Collision filtering: a pair collides when (group_a & mask_b) && (group_b & mask_a).
  std::vector<std::uint32_t> collision_group;
  std::vector<std::uint32_t> collision_mask;
  /// 1 when the particle appears in an excluded pair: only then is the exclusion list searched.
  std::vector<std::uint8_t> has_exclusions;
  /// 1: swept against particles and colliders whenever it moves further than its radius in
  /// a substep, even with WorldSettings::continuous off (Box2D's bullet).
  std::vector<std::uint8_t> bullet;
  /// Sleeping (see sleeping.cpp): seconds the particle has been slower than the sleep speed,
  /// and 1 while its island sleeps (it then does not move and costs next to nothing).
  std::vector<float> slow_time;
  std::vector<std::uint8_t> asleep;
  IdMap ids;

  std::size_t size() const { return radius.size(); }
};

}  // namespace verletpp
