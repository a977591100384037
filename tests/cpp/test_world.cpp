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

TEST(a_snapshot_restores_the_moment_and_its_future) {
  World<3> world;
  test::add_random<3>(world, 300, 1.0f, 0.1f, 5);
  Collider<3> floor;
  floor.center = Vec<3>(0.0f, -1.5f, 0.0f);
  floor.half_extents = Vec<3>(3.0f, 0.5f, 3.0f);
  world.add_collider(floor);
  std::vector<std::int64_t> a{0, 1, 2}, b{1, 2, 3};
  std::vector<float> zero(3, 0.0f);
  world.add_distance_constraints(3, a.data(), b.data(), nullptr, zero.data(), zero.data());
  world.step(1.0f / 60.0f, 30);
  const std::vector<std::uint8_t> full = world.snapshot(), state = world.snapshot(true);
  const std::uint64_t moment = world.state_hash();
  std::vector<std::uint64_t> future;
  for (int f = 0; f < 30; ++f) world.step(1.0f / 60.0f), future.push_back(world.state_hash());

  World<3> copy;  // another layout: the full snapshot replaces it
  copy.restore(full.data(), full.size());
  world.restore(state.data(), state.size());  // the same layout: state only
  CHECK(copy.state_hash() == moment);
  CHECK(world.state_hash() == moment);
  for (int f = 0; f < 30; ++f) {
    world.step(1.0f / 60.0f);
    copy.step(1.0f / 60.0f);
    CHECK(world.state_hash() == future[f]);
    CHECK(copy.state_hash() == future[f]);
  }
  // A state-only snapshot needs its layout; a cut one is refused. Neither changes the world.
  World<3> other;
  test::add_random<3>(other, 10, 1.0f, 0.1f, 6);
  const std::uint64_t before = other.state_hash();
  int thrown = 0;
  try { other.restore(state.data(), state.size()); } catch (const std::invalid_argument&) { ++thrown; }
  try { other.restore(full.data(), full.size() - 1); } catch (const std::invalid_argument&) { ++thrown; }
  CHECK(thrown == 2);
  CHECK(other.state_hash() == before && other.particles().size() == 10);
}

TEST(advance_runs_whole_frames_and_interpolates_the_last) {
  WorldSettings s;
  World<2> world(s), twin(s);
  const std::vector<float> x{0.0f, 10.0f};
  test::add<2>(world, x, 0.1f);
  test::add<2>(twin, x, 0.1f);
  // 2.5 frames: two run, half a frame left; a 10 s stall then runs the cap of 5 frames.
  CHECK_NEAR(world.advance(2.5 / 60.0), 0.5, 1e-9);
  twin.step(1.0f / 60.0f, 1);
  const float start = twin.particles().position[1];
  twin.step(1.0f / 60.0f, 1);
  CHECK(world.state_hash() == twin.state_hash());
  const float end = world.particles().position[1];
  float out[2];
  world.interpolated_positions(0.0f, out);
  CHECK(out[1] == start);
  world.interpolated_positions(1.0f, out);
  CHECK(out[1] == end);
  world.interpolated_positions(0.25f, out);
  CHECK_NEAR(out[1], start + 0.25f * (end - start), 1e-6);
  world.advance(10.0, 1.0 / 60.0, 5);
  twin.step(1.0f / 60.0f, 5);
  CHECK(world.state_hash() == twin.state_hash());
  bool refused = false;
  try {
    world.advance(-1.0);
  } catch (const std::invalid_argument&) {
    refused = true;
  }
  CHECK(refused);
}
