#pragma once
/// World-wide settings with validated defaults (see validate()).
#include <array>

namespace verletpp {

enum class Broadphase { Grid, BruteForce };

/// Upper bounds of the step counts and threads (WorldSettings::validate).
inline constexpr int kMaxSubsteps = 1000, kMaxIterations = 1000, kMaxThreads = 1024;

struct WorldSettings {
  /// Acceleration applied to every dynamic particle; only the first D entries are used.
  std::array<float, 3> gravity{0.0f, -9.81f, 0.0f};
  /// Repetitions of the four stages per frame; h = dt / substeps. 10 at 60 Hz is the rate
  /// whose contact cap (150 Hz) keeps a poured 10k pile within 5% of r (docs/architecture.md).
  int substeps = 10;
  /// Constraint solver passes per substep.
  int iterations = 3;
  /// Threads a step may use (the engine's worker team, parallel.h); 0 means OpenMP's default
  /// (OMP_NUM_THREADS, else the cores). Results never depend on it.
  int threads = 0;
  /// Loops of at least this many items may run on several threads; 0 = automatic (by the
  /// loop's cost). Results never depend on it; tests set 1 so that every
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
  /// Stiffness of particle-particle contacts in Hz, capped at a quarter of the substep rate
  /// (the stiffest the soft step keeps stable; 150 Hz is the cap at 60 Hz x 10 substeps, and
  /// 180 Hz at 8 substeps already boils a 10k pile). Under a load a contact gives way by about
  /// g / (2 pi hertz)^2 per layer it carries (11 um at 150 Hz), the same at any substep
  /// count above the cap's.
  float contact_hertz = 150.0f;
  /// Damping ratio of that spring; well above 1 so that pushing an overlap out never overshoots.
  float contact_damping_ratio = 10.0f;
  /// Islands (particles joined by touching contacts and constraints) whose every particle has
  /// been slower than `sleep_speed` (m/s) for `sleep_time` (s) fall asleep until something
  /// touches them, a constraint of theirs breaks or the API changes the world.
  bool sleep = true;
  float sleep_speed = 0.05f;
  float sleep_time = 0.5f;
  Broadphase broadphase = Broadphase::Grid;
  /// Fill World::contact_events() after every frame (off: events cost nothing).
  bool contact_events = false;
  /// Find each particle's colliders through a grid of their bounds (on from 16 colliders);
  /// off tests every collider. Either gives the same contacts, in the same order.
  bool collider_grid = true;
  /// Continuous collision against colliders: a particle that moves further than its radius
  /// in a substep is swept along its path and stopped where it first touches a collider
  /// (only such fast particles pay), so it cannot pass through a thin wall.
  bool continuous = true;

  /// Throws std::invalid_argument naming the first bad field.
  void validate() const;
};

/// Every field of WorldSettings by name, in one list: f(name, member pointer) for each, in
/// this order. The bindings' dicts and class, and the Python defaults, are read from it.
template <typename F> void for_each_setting(F&& f) {
  f("gravity", &WorldSettings::gravity);
  f("substeps", &WorldSettings::substeps);
  f("iterations", &WorldSettings::iterations);
  f("threads", &WorldSettings::threads);
  f("parallel_min_items", &WorldSettings::parallel_min_items);
  f("damping", &WorldSettings::damping);
  f("cell_size", &WorldSettings::cell_size);
  f("restitution_threshold", &WorldSettings::restitution_threshold);
  f("max_push_speed", &WorldSettings::max_push_speed);
  f("contact_hertz", &WorldSettings::contact_hertz);
  f("contact_damping_ratio", &WorldSettings::contact_damping_ratio);
  f("broadphase", &WorldSettings::broadphase);
  f("contact_events", &WorldSettings::contact_events);
  f("collider_grid", &WorldSettings::collider_grid);
  f("continuous", &WorldSettings::continuous);
  f("sleep", &WorldSettings::sleep);
  f("sleep_speed", &WorldSettings::sleep_speed);
  f("sleep_time", &WorldSettings::sleep_time);
}

}  // namespace verletpp
