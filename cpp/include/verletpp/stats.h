#pragma once
/// Counts and timings of the last frame.
#include <cstdint>

namespace verletpp {

struct StageTimes {
  double integrate_ms = 0.0;
  /// Finding the frame's contact list (grid, candidate pairs, collider contacts).
  double broadphase_ms = 0.0;
  /// The contact solve's particle pairs, gathers included; its collider passes are
  /// collide_colliders_ms, but for those that run on the pair passes' threads, which count
  /// here (solve_contacts.cpp, RidingColliders).
  double collide_particles_ms = 0.0;
  double solve_constraints_ms = 0.0;
  double collide_colliders_ms = 0.0;
  double total_ms = 0.0;
};

struct FrameStats {
  std::int64_t particles = 0;
  std::int64_t constraints = 0;
  std::int64_t colliders = 0;
  /// Overlapping particle pairs the last substep's contact solve met.
  std::int64_t contacts = 0;
  /// Overlapping particle-collider contacts the last substep's contact solve met.
  std::int64_t collider_contacts = 0;
  /// Particle-particle contacts summed over all substeps of the frame.
  std::int64_t contacts_all_substeps = 0;
  std::int64_t grid_cells = 0;
  /// Contact-list searches this frame: 0 when the frame kept the last frame's list.
  int list_builds = 0;
  /// Particle pairs in the contact list the frame ended with, touching or within their skins
  /// (contacts is the touching part); the passes skip those parked out of reach and those of
  /// two sleepers.
  std::int64_t list_pairs = 0;
  /// Pairs added to the frame's lists between searches, for particles that outran their
  /// skins (a landing, a kick): the list would have missed them.
  std::int64_t patched_pairs = 0;
  std::int64_t broken_constraints = 0;
  int substeps = 0;
  int threads = 0;
  /// Wall time per stage, summed over the frame's substeps.
  StageTimes time;
};

}  // namespace verletpp
