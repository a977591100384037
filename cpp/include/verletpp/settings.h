#pragma once
/// World-wide settings with validated defaults (see validate()).
#include <array>

namespace verletpp {

enum class Broadphase { Grid, BruteForce };

struct WorldSettings {
  /// Acceleration applied to every dynamic particle; only the first D entries are used.
  std::array<float, 3> gravity{0.0f, -9.81f, 0.0f};
  /// Repetitions of the four stages per frame; h = dt / substeps.
  int substeps = 8;
  /// Constraint solver passes per substep.
  int iterations = 4;
  /// OpenMP threads; 0 means the OpenMP default. Results never depend on it.
  int threads = 0;
  /// Loops of at least this many items may run on several threads; 0 = automatic (by the
  /// loop's cost and OMP_WAIT_POLICY). Results never depend on it; tests set 1 so that every
  /// parallel path runs on small scenes.
  int parallel_min_items = 0;
  /// Linear damping rate in 1/s: velocity decays as exp(-damping t).
  float damping = 0.0f;
  /// Broadphase cell edge; 0 means twice the largest radius (the smallest correct size).
  float cell_size = 0.0f;
  /// Normal speeds (m/s) below which restitution is not applied, so resting contacts stay at rest.
  float restitution_threshold = 0.5f;
  /// Fastest separating speed (m/s) a contact's push-out may give: an overlap is removed at
  /// once, but does not launch the pair. Infinity gives plain Verlet (push = velocity).
  float max_push_speed = 3.0f;
  Broadphase broadphase = Broadphase::Grid;
  /// Fill World::contact_events() after every frame (off: events cost nothing).
  bool contact_events = false;

  /// Throws std::invalid_argument naming the first bad field.
  void validate() const;
};

}  // namespace verletpp
