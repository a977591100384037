// World bookkeeping: stable ids, validation that leaves the world unchanged.
#include <stdexcept>

#include "check.h"
#include "world_helpers.h"

using namespace verletpp;

TEST(removal_keeps_ids_stable_and_drops_attached_constraints) {
  World<2> world;
  const std::vector<float> x{0, 0, 1, 0, 2, 0, 3, 0};
  test::add<2>(world, x, 0.1f);
  std::vector<std::int64_t> a{0, 1, 2}, b{1, 2, 3};
  std::vector<float> zero(3, 0.0f);
  world.add_distance_constraints(3, a.data(), b.data(), nullptr, zero.data(), zero.data());
  const std::int64_t gone = 1;
  world.remove_particles(&gone, 1);
  CHECK(world.particles().size() == 3);
  CHECK(world.particle_row(3) == 2);
  CHECK(world.particles().position[2 * world.particle_row(2)] == 2.0f);
  CHECK(world.distance_constraints().size() == 1);
  CHECK(world.distance_constraints().ids.id_of(0) == 2);
  bool threw = false;
  try {
    world.particle_row(1);
  } catch (const std::out_of_range&) {
    threw = true;
  }
  CHECK(threw);
}

TEST(bad_input_throws_and_changes_nothing) {
  World<2> world;
  const std::vector<float> x{0, 0, 1, 0};
  test::add<2>(world, x, 0.1f);
  const std::uint64_t before = world.state_hash();
  const float bad_x[4] = {0, 0, NAN, 1}, radii[2] = {0.1f, -0.1f}, w[2] = {1, 1};
  const std::uint32_t m[2] = {0, 0};
  int thrown = 0;
  try { world.add_particles(2, bad_x, radii, w, m); } catch (const std::invalid_argument&) { ++thrown; }
  try { world.add_particles(2, x.data(), radii, w, m); } catch (const std::invalid_argument&) { ++thrown; }
  const std::int64_t a = 0, b = 7, self = 0;
  const float zero = 0;
  try { world.add_distance_constraints(1, &a, &b, nullptr, &zero, &zero); } catch (const std::out_of_range&) { ++thrown; }
  try { world.add_distance_constraints(1, &a, &self, nullptr, &zero, &zero); } catch (const std::invalid_argument&) { ++thrown; }
  try { world.step(-1.0f); } catch (const std::invalid_argument&) { ++thrown; }
  CHECK(thrown == 5);
  CHECK(world.state_hash() == before);
  CHECK(world.particles().size() == 2);
  CHECK(world.distance_constraints().size() == 0);
}
