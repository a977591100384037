#pragma once
/// Constraint stores. Rows refer to particle rows (not ids); the world remaps them
/// when particles are removed.
#include <cstdint>
#include <vector>

#include "verletpp/id_map.h"

namespace verletpp {

/// XPBD distance constraints |x_a - x_b| = rest_length.
struct DistanceConstraints {
  std::vector<std::int32_t> a, b;
  std::vector<float> rest_length;
  /// Inverse stiffness in m/N (0 = rigid), XPBD style: independent of substeps and iterations.
  std::vector<float> compliance;
  /// |length - rest| / rest above which the constraint breaks; 0 = never.
  std::vector<float> break_strain;
  /// Damping rate (1/s) of the relative speed along the constraint: a damped spring.
  std::vector<float> damping;
  /// 1 = a rope or tether: it resists stretching only and is slack when shorter than rest.
  std::vector<std::uint8_t> tether;
  /// Accumulated XPBD multiplier of the current substep.
  std::vector<float> lambda;
  IdMap ids;

  /// Solve order: rows grouped by colour so that no two rows of a colour share a particle
  /// (they can run in parallel with a result independent of the thread count).
  std::vector<std::int32_t> order;
  std::vector<std::int32_t> colour_begin;  // colour c is order[colour_begin[c] .. colour_begin[c+1])
  bool order_dirty = true;

  std::size_t size() const { return a.size(); }
};

/// XPBD pins: particle row held at a world-space target (mouse drag, hanging anchors).
template <int D> struct Pins {
  std::vector<std::int32_t> particle;
  std::vector<float> target;  // D per pin
  std::vector<float> compliance;
  std::vector<float> lambda;
  IdMap ids;

  std::size_t size() const { return particle.size(); }
};

}  // namespace verletpp
