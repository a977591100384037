// Long-range attachments: adding them (with their checks), removing them, following their
// particles and links, and their pass in stage 3.
#include <algorithm>
#include <stdexcept>

#include "constraint_passes.h"
#include "snapshot_checks.h"
#include "validate.h"
#include "verletpp/world.h"

namespace verletpp {

template <int D> std::int64_t World<D>::add_long_range_attachments(const LongRangeAttachmentBatch& batch) {
  require((batch.path_first == nullptr) == (batch.path_last == nullptr), "path_first and path_last must be given together");
  const std::size_t count = batch.count;
  std::vector<std::int32_t> anchors(count), particles(count);
  const IdMap& links = constraints_.distance.ids;
  for (std::size_t k = 0; k < count; ++k) {
    anchors[k] = static_cast<std::int32_t>(particle_row(batch.anchors[k], "anchors", k));
    particles[k] = static_cast<std::int32_t>(particle_row(batch.particles[k], "particles", k));
    require(anchors[k] != particles[k], element("particles", k) + " is its own anchor");
    if (batch.rest_lengths) {
      require_finite_at_least(batch.rest_lengths[k], 0.0f, element("rest_length", k));
      require_coordinate(batch.rest_lengths[k], element("rest_length", k));
    }
    if (batch.path_first && batch.path_first[k] >= 0) {
      const std::int64_t first = batch.path_first[k], last = batch.path_last[k];
      require(first <= last && links.index_of(first) >= 0 && links.index_of(last) >= 0,
              element("path", k) + " must name distance constraint ids first <= last, got " + std::to_string(first) +
                  ".." + std::to_string(last));
    }
  }
  LongRangeAttachments& s = constraints_.long_range;
  for (std::size_t k = 0; k < count; ++k) {
    s.anchor.push_back(anchors[k]);
    s.particle.push_back(particles[k]);
    s.rest_length.push_back(batch.rest_lengths ? batch.rest_lengths[k]
                                               : (row<D>(particles_.position.data(), anchors[k]) -
                                                  row<D>(particles_.position.data(), particles[k])).norm());
    const bool has_path = batch.path_first && batch.path_first[k] >= 0;
    s.path_first.push_back(has_path ? batch.path_first[k] : -1);
    s.path_last.push_back(has_path ? batch.path_last[k] : -1);
  }
  wake_all();  // an edit may move what sleeps
  return s.ids.append(count);
}

template <int D> void World<D>::remove_long_range_attachments(const std::int64_t* ids, std::size_t count) {
  constraints_.long_range.remove_rows(keep_all_but(constraints_.long_range.ids, ids, count, "ids", "long-range attachment"));
  wake_all();  // an edit may move what sleeps
}

void LongRangeAttachments::remove_rows(const std::vector<bool>& keep) {
  const std::vector<std::int64_t> remap = ids.compact(keep);
  for (auto* rows : {&anchor, &particle}) compact_rows(*rows, remap);
  compact_rows(rest_length, remap);
  compact_rows(path_first, remap);
  compact_rows(path_last, remap);
}

void LongRangeAttachments::follow_particles(const std::vector<std::int64_t>& remap) {
  std::vector<bool> keep(size());
  for (std::size_t k = 0; k < size(); ++k)
    keep[k] = remap_rows(&anchor[k], 1, remap) & remap_rows(&particle[k], 1, remap);
  remove_rows(keep);
}

void LongRangeAttachments::follow_links(const IdMap& links) {
  if (std::find_if(path_first.begin(), path_first.end(), [](std::int64_t f) { return f >= 0; }) == path_first.end()) return;
  const std::size_t issued = static_cast<std::size_t>(links.issued());
  std::vector<std::int64_t> present_before(issued + 1, 0);
  for (std::size_t id = 0; id < issued; ++id)
    present_before[id + 1] = present_before[id] + (links.index_of(static_cast<std::int64_t>(id)) >= 0);
  std::vector<bool> keep(size(), true);
  bool any = false;
  for (std::size_t k = 0; k < size(); ++k) {
    const std::int64_t first = path_first[k], last = path_last[k];
    if (first < 0) continue;
    // A path beyond the ids issued (a malformed snapshot) is not whole either.
    const bool whole = static_cast<std::size_t>(last) < issued &&
                       present_before[last + 1] - present_before[first] == last - first + 1;
    if (!whole) keep[k] = false, any = true;
  }
  if (any) remove_rows(keep);
}

// A rigid tether projected only when too long (PBD: no compliance, so no multiplier):
// C = |x_p - x_a| - L > 0, dlambda = -C / (w_a + w_p). Serial in row order: attachments of
// one anchor all share it.
template <int D> void solve_long_range_pass(Particles<D>& p, const LongRangeAttachments& s) {
  for (std::size_t k = 0; k < s.size(); ++k) {
    const std::size_t a = static_cast<std::size_t>(s.anchor[k]), b = static_cast<std::size_t>(s.particle[k]);
    const float wa = p.inverse_mass[a], wb = p.inverse_mass[b];
    if (wa + wb <= 0.0f) continue;
    const Vec<D> delta = row<D>(p.position.data(), a) - row<D>(p.position.data(), b);
    const float length = delta.norm();
    const float violation = length - s.rest_length[k];
    if (violation <= 0.0f) continue;  // slack
    const Vec<D> step = (-violation / ((wa + wb) * length)) * delta;
    move_particle<D>(p, a, wa * step);
    move_particle<D>(p, b, -wb * step);
  }
}

void LongRangeAttachments::check_snapshot_layout(std::size_t particles) const {
  using namespace snapshot;
  const std::size_t m = anchor.size();
  require_size(particle, m, "attachment particle"), require_size(rest_length, m, "attachment rest_length");
  require_size(path_first, m, "path_first"), require_size(path_last, m, "path_last");
  require_rows(anchor, particles, "a long-range attachment"), require_rows(particle, particles, "a long-range attachment");
  require_ids(ids, m, "long-range attachments");
  require_all(rest_length, finite_at_least_0, "attachment rest_length");
  for (std::size_t k = 0; k < m; ++k)
    if ((path_first[k] < 0) != (path_last[k] < 0) || path_first[k] > path_last[k]) fail("an attachment's path is malformed");
}

#define VERLETPP_INSTANTIATE(D)                                                                    \
  template std::int64_t World<D>::add_long_range_attachments(const LongRangeAttachmentBatch&);     \
  template void World<D>::remove_long_range_attachments(const std::int64_t*, std::size_t);         \
  template void solve_long_range_pass<D>(Particles<D>&, const LongRangeAttachments&);
VERLETPP_INSTANTIATE(2)
VERLETPP_INSTANTIATE(3)
#undef VERLETPP_INSTANTIATE

}  // namespace verletpp
