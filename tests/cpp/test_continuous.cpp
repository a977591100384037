// Continuous collision between particles and rays that report every hit, through the C++ API.
#include <cmath>

#include "check.h"
#include "world_helpers.h"

using namespace verletpp;

namespace {

WorldSettings weightless(bool continuous) {
  WorldSettings s;
  s.gravity = {0.0f, 0.0f, 0.0f};
  s.continuous = continuous;
  return s;
}

/// A 0.05 m sphere at 300 m/s (0.625 m a substep at 60 Hz x 8) aimed at a fixed one 0.5 m
/// ahead: where it ends after one frame.
float shot_end(bool continuous, bool bullet) {
  World<2> world(weightless(continuous));
  const std::vector<float> target{0.0f, 0.0f};
  test::add<2>(world, target, 0.05f, 0.0f);
  const float x[2] = {-0.5f, 0.0f}, r = 0.05f, w = 1.0f;
  const std::uint32_t m = 0;
  const double v[2] = {300.0, 0.0};
  const std::int64_t id = world.add_particles(1, x, &r, &w, &m, v);
  const std::uint8_t flag = bullet ? 1 : 0;
  world.set_bullets(&id, 1, &flag);
  world.step(1.0f / 60.0f);
  return world.particles().position[2];
}

}  // namespace

TEST(a_fast_particle_stops_touching_the_particle_in_its_path) {
  CHECK_NEAR(shot_end(true, false), -0.1f, 1e-4);  // touching: centres two radii apart
  CHECK_NEAR(shot_end(false, true), -0.1f, 1e-4);  // a bullet with the world setting off
  CHECK(shot_end(false, false) > 1.0f);            // not swept: straight through
}

TEST(raycast_all_lists_every_sphere_on_the_ray_nearest_first) {
  World<2> world(weightless(true));
  const std::vector<float> x{3.0f, 0.0f, 1.0f, 0.0f, 2.0f, 0.05f, 2.0f, 1.0f};
  test::add<2>(world, x, 0.2f);
  const float origin[2] = {0.0f, 0.0f}, direction[2] = {2.0f, 0.0f};
  const RayHitList<2> list = world.raycast_all(origin, direction, 1, 10.0f);
  CHECK(list.offsets.size() == 2 && list.offsets[1] == 3);
  CHECK(list.hits.size() == 3);
  if (list.hits.size() == 3) {
    CHECK(list.hits[0].particle == 1 && list.hits[1].particle == 2 && list.hits[2].particle == 0);
    CHECK_NEAR(list.hits[0].distance, 0.8f, 1e-5);
    CHECK_NEAR(list.hits[1].distance, 2.0f - std::sqrt(0.04f - 0.0025f), 1e-5);
    CHECK_NEAR(list.hits[2].distance, 2.8f, 1e-5);
  }
  const std::vector<RayHit<2>> first = world.raycast(origin, direction, 1, 10.0f);
  CHECK(first.size() == 1 && first[0].particle == 1);
}
