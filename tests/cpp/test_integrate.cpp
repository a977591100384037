// Stage 1 against the closed form of position Verlet.
#include "check.h"
#include "world_helpers.h"

using namespace verletpp;

// x_k = x_0 + g h^2 k (k + 1) / 2 exactly, for the recurrence d += g h^2, x += d.
template <int D> void check_free_fall(float x0, float tolerance_fraction) {
  WorldSettings s;
  s.substeps = 8;
  World<D> world(s);
  std::vector<float> start(D, x0);
  test::add<D>(world, start, 0.1f);
  const float dt = 1.0f / 60.0f, h = dt / 8.0f;
  const int frames = 60;
  world.step(dt, frames);
  const double k = 8.0 * frames;
  const double expected_drop = 9.81 * double(h) * double(h) * k * (k + 1) / 2;
  const double drop = double(x0) - world.particles().position[1];
  CHECK_NEAR(drop, expected_drop, tolerance_fraction * expected_drop);
  CHECK_NEAR(world.particles().position[0], x0, 1e-6 * std::max(1.0f, std::abs(x0)));
}

TEST(free_fall_matches_verlet_sum_2d) { check_free_fall<2>(0.0f, 1e-5f); }
TEST(free_fall_matches_verlet_sum_3d) { check_free_fall<3>(0.0f, 1e-5f); }
// 1 km from the origin float spacing (6e-5 m) exceeds g h^2 (4e-5 m): the displacement
// form keeps the fall within 1% (issue requirement); measured error is far smaller.
TEST(free_fall_far_from_origin_2d) { check_free_fall<2>(1000.0f, 0.01f); }
TEST(free_fall_far_from_origin_3d) { check_free_fall<3>(1000.0f, 0.01f); }

TEST(kinematic_particles_move_by_their_velocity_only) {
  World<2> world;
  const std::vector<float> x{0.0f, 0.0f};
  const std::int64_t id = test::add<2>(world, x, 0.1f, 0.0f);
  const double v[2] = {2.0, 0.0};
  world.set_velocities(&id, 1, v);
  world.step(1.0f / 60.0f, 60);
  CHECK_NEAR(world.particles().position[0], 2.0, 1e-4);
  CHECK_NEAR(world.particles().position[1], 0.0, 1e-7);
}
