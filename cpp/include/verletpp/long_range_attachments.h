#pragma once
/// Long-range attachments: the tethers that keep a rope from stretching under a heavy load
/// (the store; cpp/src/long_range_attachments.cpp adds, removes and solves them).
#include <cstdint>
#include <vector>

#include "verletpp/id_map.h"

namespace verletpp {

/// What World::add_long_range_attachments takes: `count` attachments from particle id
/// anchors[k] to particle id particles[k]. Optional arrays (null: the default for every row):
struct LongRangeAttachmentBatch {
  std::size_t count = 0;
  const std::int64_t* anchors = nullptr;
  const std::int64_t* particles = nullptr;
  const float* rest_lengths = nullptr;  ///< m; null: the current distances
  /// The distance constraint ids [path_first, path_last] of the links between anchor and
  /// particle, -1 for none; both null (no paths) or both given.
  const std::int64_t* path_first = nullptr;
  const std::int64_t* path_last = nullptr;
};

/// Long-range attachments (Kim et al. 2012, "Long range attachments"): a rigid tether from
/// a rope's anchor to a particle further down, its rest the rope's length to there. It is
/// slack while the rope is shorter and stops it at that length, so a heavy load cannot
/// stretch the rope however few iterations run. It is not a link: it is never drawn, bears
/// no tension and never breaks; it goes when any link of its path goes (cut, broken, a
/// particle removed), so it never holds a rope that is no longer connected.
struct LongRangeAttachments {
  std::vector<std::int32_t> anchor, particle;  // particle rows
  std::vector<float> rest_length;
  /// Distance constraint ids of the path's first and last link; -1 when it has none.
  std::vector<std::int64_t> path_first, path_last;
  IdMap ids;

  std::size_t size() const { return anchor.size(); }
  void remove_rows(const std::vector<bool>& keep);
  /// Follows a particle removal (remap: old row -> new row or -1); rows that lost an end go.
  void follow_particles(const std::vector<std::int64_t>& remap);
  /// Drops the attachments whose path is no longer whole in `links` (the distance
  /// constraints' ids): with present[id] over the ids issued, a prefix sum tells in O(1)
  /// per attachment whether its id range is complete.
  void follow_links(const IdMap& links);

  /// Throws std::invalid_argument unless a snapshot's layout of this store is one add_* could
  /// have made (sizes, rows within `particles`, values in range).
  void check_snapshot_layout(std::size_t particles) const;
  void check_snapshot_state(const LongRangeAttachments&) const {}  // no state fields

  template <typename F, typename... S> static void layout_fields(F&& f, S&... s) {
    f(s.anchor...), f(s.particle...), f(s.rest_length...), f(s.path_first...), f(s.path_last...), f(s.ids...);
  }
  template <typename F, typename... S> static void state_fields(F&&, S&...) {}
};

}  // namespace verletpp
