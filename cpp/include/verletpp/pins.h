#pragma once
/// Pins: particles held at world points (the store; cpp/src/pins.cpp adds, moves, removes
/// and solves them).
#include <cstdint>
#include <vector>

#include "verletpp/id_map.h"

namespace verletpp {

/// XPBD pins: particle row held at a world-space target (mouse drag, hanging anchors).
template <int D> struct Pins {
  std::vector<std::int32_t> particle;
  std::vector<float> target;  // D per pin
  std::vector<float> compliance;
  std::vector<float> lambda;
  IdMap ids;

  std::size_t size() const { return particle.size(); }
  void remove_rows(const std::vector<bool>& keep);
  /// Follows a particle removal (remap: old row -> new row or -1); pins of removed particles go.
  void follow_particles(const std::vector<std::int64_t>& remap);

  /// Throws std::invalid_argument unless a snapshot's layout of this store is one add_* could
  /// have made (sizes, rows within `particles`, values in range).
  void check_snapshot_layout(std::size_t particles) const;
  /// The same for the state fields of `state`, read for this layout.
  void check_snapshot_state(const Pins& state) const;

  template <typename F, typename... S> static void layout_fields(F&& f, S&... s) {
    f(s.particle...), f(s.compliance...), f(s.ids...);
  }
  template <typename F, typename... S> static void state_fields(F&& f, S&... s) { f(s.target...); }
};

}  // namespace verletpp
