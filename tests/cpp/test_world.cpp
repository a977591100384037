// World bookkeeping: stable ids, validation that leaves the world unchanged.
#include <functional>
#include <stdexcept>
#include <string>
#include <tuple>

#include "check.h"
#include "world_helpers.h"

using namespace verletpp;

TEST(removal_keeps_ids_stable_and_drops_attached_constraints) {
  World<2> world;
  const std::vector<float> x{0, 0, 1, 0, 2, 0, 3, 0};
  test::add<2>(world, x, 0.1f);
  std::vector<std::int64_t> a{0, 1, 2}, b{1, 2, 3};
  world.add_distance_constraints({3, a.data(), b.data()});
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

// The C++ half of tests/python/test_api.py's bad-input suite: the core is where every value
// is checked, so each case must throw naming its argument and leave the world as it was
// (state hash, layout fingerprint: constraints, exclusions, materials; counts; settings).
TEST(bad_input_throws_naming_the_argument_and_changes_nothing) {
  World<2> world;
  const std::vector<float> x{0, 0, 1, 0, 1, 1, 0, 1};
  test::add<2>(world, x, 0.1f);
  const float kinematic_x[2] = {5, 5}, r = 0.1f, no_mass = 0.0f;
  const std::uint32_t m0 = 0;
  const std::int64_t fixed = world.add_particles(1, kinematic_x, &r, &no_mass, &m0);
  const std::int64_t a0 = 0, a1 = 1;
  const float zero = 0.0f;
  world.add_distance_constraints({1, &a0, &a1});
  world.step(1.0f / 60.0f, 3);
  auto state = [&] {
    return std::make_tuple(world.state_hash(), world.layout_fingerprint(), world.particles().size(),
                           world.constraints().size(), world.materials().size(), world.excluded_pairs().size(),
                           world.settings().substeps);
  };
  const auto before = state();

  const float nan = NAN, minus = -1.0f, big = 1.5f;
  const std::int64_t unknown = 99, ring[6] = {0, 1, 1, 2, 2, 0}, open_ring[6] = {0, 1, 1, 2, 0, 2};
  const std::int64_t triple_a = 0, triple_b = 1, triple_c = 2, size2 = 2, repeated[2] = {0, 0};
  const std::int64_t only_fixed[1] = {fixed}, size1 = 1;
  const float lo = 1.0f, hi = 0.5f, far_lo = -4.0f, far_hi = 4.0f, target[2] = {NAN, 0}, good_target[2] = {0, 0};
  struct Case {
    const char* argument;
    std::function<void()> call;
  };
  const std::vector<Case> cases = {
      {"a[0]", [&] { world.add_distance_constraints({1, &unknown, &a1}); }},
      {"itself", [&] { world.add_distance_constraints({1, &a0, &a0}); }},
      {"rest_length[0]", [&] { world.add_distance_constraints({1, &a0, &a1, &minus}); }},
      {"compliance[0]", [&] { world.add_distance_constraints({1, &a0, &a1, nullptr, &nan}); }},
      {"break_strain[0]", [&] { world.add_distance_constraints({1, &a0, &a1, nullptr, nullptr, &minus}); }},
      {"damping[0]", [&] { world.add_distance_constraints({1, &a0, &a1, nullptr, nullptr, nullptr, nullptr, &minus}); }},
      {"friction", [&] { world.add_material(Material{-0.1f, 0.0f}); }},
      {"restitution", [&] { world.add_material(Material{0.0f, 1.5f}); }},
      {"three different", [&] { world.add_angle_constraints({1, &a0, &a0, &triple_c}); }},
      {"c[0]", [&] { world.add_angle_constraints({1, &triple_a, &triple_b, &unknown}); }},
      {"min_angle[0]", [&] { world.add_angle_constraints({1, &triple_a, &triple_b, &triple_c, &nan, &nan}); }},
      {"max_angle[0]", [&] { world.add_angle_constraints({1, &triple_a, &triple_b, &triple_c, &lo, &hi}); }},
      {"max_angle[0]", [&] { world.add_angle_constraints({1, &triple_a, &triple_b, &triple_c, &far_lo, &far_hi}); }},
      {"compliance[0]", [&] { world.add_angle_constraints({1, &triple_a, &triple_b, &triple_c, nullptr, nullptr, &minus}); }},
      {"stiffness[0]", [&] { world.add_shape_groups({1, &size2, ring, &big}); }},
      {"ids of shape group 0", [&] { world.add_shape_groups({1, &size2, repeated}); }},
      {"ids of shape group 0", [&] { world.add_shape_groups({1, &size1, only_fixed}); }},
      {"pressure", [&] { world.add_volume_constraint(3, ring, 0.0f, 0.0f); }},
      {"faces", [&] { world.add_volume_constraint(3, open_ring, 1.0f, 0.0f); }},
      {"rest_volume", [&] { world.add_volume_constraint(3, ring, 1.0f, 0.0f, &zero); }},
      {"compliance", [&] { world.add_volume_constraint(3, ring, 1.0f, -1.0f); }},
      {"targets[0]", [&] { world.add_pins(1, &a0, target, &zero); }},
      {"compliance[0]", [&] { world.add_pins(1, &a0, good_target, &minus); }},
      {"ids[0]", [&] { world.remove_distance_constraints(&unknown, 1); }},
      {"b[0]", [&] { world.exclude_collisions(&a0, &unknown, 1); }},
      {"dt", [&] { world.step(-1.0f); }},
  };
  for (const Case& c : cases) {
    std::string message;
    try {
      c.call();
    } catch (const std::exception& error) {
      message = error.what();
    }
    if (message.find(c.argument) == std::string::npos)
      test::fail(__FILE__, __LINE__, std::string("expected an error naming '") + c.argument + "', got '" + message + "'");
    CHECK(state() == before);
  }
}

TEST(a_snapshot_restores_the_moment_and_its_future) {
  World<3> world;
  test::add_random<3>(world, 300, 1.0f, 0.1f, 5);
  Collider<3> floor;
  floor.center = Vec<3>(0.0f, -1.5f, 0.0f);
  floor.half_extents = Vec<3>(3.0f, 0.5f, 3.0f);
  world.add_collider(floor);
  std::vector<std::int64_t> a{0, 1, 2}, b{1, 2, 3};
  world.add_distance_constraints({3, a.data(), b.data()});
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
