#pragma once
/// Contacts at the end of a frame, as flat arrays a game can scan without per-event objects.
#include <cstdint>
#include <vector>

namespace verletpp {

/// Filled after every frame when WorldSettings::contact_events is on (otherwise only when
/// World::update_contact_events() is called). Particles are named by id, colliders by index.
template <int D> struct ContactEvents {
  /// Particle pairs in contact: (a, b) ids with a < b, 2 per contact, sorted.
  std::vector<std::int64_t> pairs;
  /// Per particle contact: the middle of the overlap (D), the normal from b to a (D), depth.
  std::vector<float> points, normals, depths;
  /// Particle-collider contacts: (particle id, collider index), 2 per contact, sorted.
  std::vector<std::int64_t> collider_pairs;
  /// Per collider contact: the surface point (D), the outward normal (D), depth.
  std::vector<float> collider_points, collider_normals, collider_depths;
  /// Pairs (same layout as pairs / collider_pairs) that began or ended touching since the
  /// previous update.
  std::vector<std::int64_t> began, ended, collider_began, collider_ended;

  std::size_t size() const { return pairs.size() / 2; }
  std::size_t collider_size() const { return collider_pairs.size() / 2; }
};

}  // namespace verletpp
