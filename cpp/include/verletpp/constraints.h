#pragma once
/// Every constraint type of a world. Each type is one store with its own header and one
/// source file (add, checks, removal, solve); this aggregate lets the world treat them alike.
/// Rows refer to particle rows (not ids); a particle removal remaps them, and a constraint
/// that loses any of its particles goes with them (a shape group only loses the member).
#include <cstdint>
#include <vector>

#include "verletpp/angle_constraints.h"
#include "verletpp/distance_constraints.h"
#include "verletpp/long_range_attachments.h"
#include "verletpp/particles.h"
#include "verletpp/pins.h"
#include "verletpp/shape_groups.h"
#include "verletpp/volume_constraints.h"

namespace verletpp {

/// Every constraint of a world, solved together in stage 3.
template <int D> struct Constraints {
  DistanceConstraints distance;
  LongRangeAttachments long_range;
  AngleConstraints angles;
  ShapeGroups<D> shapes;
  VolumeConstraints volumes;
  Pins<D> pins;

  std::size_t size() const {
    return distance.size() + long_range.size() + angles.size() + shapes.size() + volumes.size() + pins.size();
  }
  /// visit(row) for every particle row that some constraint acts on (once per use).
  template <typename Visit> void for_each_row(Visit&& visit) const {
    for (const std::vector<std::int32_t>* rows : {&distance.a, &distance.b, &long_range.anchor, &long_range.particle,
                                                  &angles.a, &angles.b, &angles.c, &shapes.members, &volumes.members,
                                                  &pins.particle})
      for (std::int32_t row : *rows) visit(static_cast<std::size_t>(row));
  }
  /// Removes distance rows (cut, broken) and the long-range attachments whose path they were on.
  void remove_distance_rows(const std::vector<bool>& keep) {
    distance.remove_rows(keep);
    long_range.follow_links(distance.ids);
  }
  void follow_particles(const std::vector<std::int64_t>& remap, const Particles<D>& particles) {
    distance.follow_particles(remap);
    long_range.follow_particles(remap);
    long_range.follow_links(distance.ids);
    angles.follow_particles(remap);
    shapes.follow_particles(remap, particles);
    volumes.follow_particles(remap, D);
    pins.follow_particles(remap);
  }
  /// A snapshot's checks, store by store (see each store's check_snapshot_*).
  void check_snapshot_layout(std::size_t particles) const {
    distance.check_snapshot_layout(particles);
    angles.check_snapshot_layout(particles);
    shapes.check_snapshot_layout(particles);
    volumes.check_snapshot_layout(particles, D);
    pins.check_snapshot_layout(particles);
    long_range.check_snapshot_layout(particles);
  }
  void check_snapshot_state(const Constraints& state) const {
    distance.check_snapshot_state(state.distance);
    angles.check_snapshot_state(state.angles);
    shapes.check_snapshot_state(state.shapes);
    volumes.check_snapshot_state(state.volumes);
    pins.check_snapshot_state(state.pins);
  }
  /// What a snapshot saves of every store, store by store.
  template <typename F, typename... C> static void layout_fields(F&& f, C&... c) {
    DistanceConstraints::layout_fields(f, c.distance...);
    AngleConstraints::layout_fields(f, c.angles...);
    ShapeGroups<D>::layout_fields(f, c.shapes...);
    VolumeConstraints::layout_fields(f, c.volumes...);
    Pins<D>::layout_fields(f, c.pins...);
    LongRangeAttachments::layout_fields(f, c.long_range...);
  }
  template <typename F, typename... C> static void state_fields(F&& f, C&... c) {
    DistanceConstraints::state_fields(f, c.distance...);
    AngleConstraints::state_fields(f, c.angles...);
    ShapeGroups<D>::state_fields(f, c.shapes...);
    VolumeConstraints::state_fields(f, c.volumes...);
    Pins<D>::state_fields(f, c.pins...);
  }
};

}  // namespace verletpp
