// Stage 1 against the closed form of position Verlet.
#include "check.h"
#include "world_helpers.h"
#include "../../cpp/src/outrun_check.h"
#include "../../cpp/src/stages.h"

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

// The integration passes over fours of sleepers held still (ContactList::awake_fours); the
// patch's check must then come out as if it had visited them: same motion, same marks,
// same sums. Slots 0-23 sleep (held: inverse mass and displacement zero, at their
// origins), and so do 1100-1299; the rest move. A sleeper whose skin is shorter than the
// common motion is marked, so its four may not be passed over.
static void check_held_fours_passed_over(float common_x, bool paths) {
  constexpr int D = 2;
  const std::int64_t n = 2102;  // three blocks of the check, the last one short and ending in a tail
  std::vector<float> x(n * D), d(n * D), w(n), r(n), skin(n), motion(n * D), margin(n);
  std::vector<std::uint32_t> parked_begin(n + 1);
  std::vector<std::uint8_t> moving((n + 3) / 4, 0);
  std::uint32_t seed = 12345;
  auto next = [&] { return (seed = seed * 1664525u + 1013904223u) / 4294967296.0f; };
  for (std::int64_t k = 0; k < n; ++k) {
    const bool held = k < 24 || (k >= 1100 && k < 1300);
    x[k * D] = 1.0f + 10.0f * next(), x[k * D + 1] = 1.0f + 10.0f * next();
    d[k * D] = held ? 0.0f : 0.02f * (next() - 0.5f), d[k * D + 1] = held ? 0.0f : 0.02f * (next() - 0.5f);
    w[k] = held ? 0.0f : 1.0f;
    r[k] = 0.1f;
    skin[k] = k == 1200 ? 0.001f : 0.02f + 0.05f * next();  // slot 1200 sleeps with a short skin
    motion[k * D] = d[k * D], motion[k * D + 1] = d[k * D + 1];
    margin[k] = 0.01f;
    parked_begin[k + 1] = parked_begin[k] + (k % 7 == 0);
    if (!held) moving[k / 4] = 1;
  }
  const std::vector<float> origin = x;
  auto run = [&](const std::uint8_t* fours, std::vector<float>& xs, std::vector<float>& ds,
                 std::vector<OutrunBlock<D>>& blocks) {
    xs = x, ds = d;
    OutrunCheck<D> check;
    check.origin = origin.data();
    check.skin = skin.data();
    check.common = Vec<D>(common_x, -0.004f);
    check.blocks = &blocks;
    if (paths) {
      check.motion = motion.data();
      check.path_margin = margin.data();
      check.path_parked_begin = parked_begin.data();
      check.steps = 1.0f;
      check.half_fall = Vec<D>(0.0f, -0.0001f);
      check.half_fall_norm = 0.0001f;
    }
    return integrate<D>(xs.data(), ds.data(), w.data(), r.data(), n, Vec<D>(0.0f, -0.0002f), 1.0f, 1, &check, fours);
  };
  std::vector<float> x_all, d_all, x_skip, d_skip;
  std::vector<OutrunBlock<D>> blocks_all, blocks_skip;
  CHECK(run(nullptr, x_all, d_all, blocks_all) == run(moving.data(), x_skip, d_skip, blocks_skip));
  CHECK(x_all == x_skip);
  CHECK(d_all == d_skip);
  CHECK(blocks_all.size() == blocks_skip.size());
  std::size_t marks = 0;
  for (std::size_t b = 0; b < blocks_all.size(); ++b) {
    CHECK(blocks_all[b].marked == blocks_skip[b].marked);
    CHECK(blocks_all[b].strayed == blocks_skip[b].strayed);
    CHECK(blocks_all[b].dynamic == blocks_skip[b].dynamic);
    CHECK((blocks_all[b].offset.array() == blocks_skip[b].offset.array()).all());
    marks += blocks_all[b].marked.size();
  }
  CHECK(marks > 0);  // the check marked something, so the comparison means something
}

// A common motion of 5 mm: only slot 1200's four of sleepers is visited.
TEST(held_fours_passed_over_check_the_same) { check_held_fours_passed_over(0.003f, false); }
TEST(held_fours_passed_over_check_the_same_with_paths) { check_held_fours_passed_over(0.003f, true); }
// Of 5 cm: longer than most skins, so most fours of sleepers are visited and marked.
TEST(held_fours_with_short_skins_are_visited) { check_held_fours_passed_over(0.05f, false); }

// Without the check (motion in row order), the fours of sleepers are passed over too.
TEST(held_fours_passed_over_integrate_the_same) {
  constexpr int D = 3;
  const std::int64_t n = 1003;
  std::vector<float> x(n * D), d(n * D), w(n), r(n, 0.1f);
  std::vector<std::uint8_t> moving((n + 3) / 4, 0);
  for (std::int64_t k = 0; k < n; ++k) {
    const bool held = k % 16 < 8;
    for (int c = 0; c < D; ++c) x[k * D + c] = 1.0f + 0.5f * float(k % 13) + float(c), d[k * D + c] = held ? 0.0f : 0.3f;
    w[k] = held ? 0.0f : 1.0f;
    if (!held) moving[k / 4] = 1;
  }
  std::vector<float> x_all = x, d_all = d, x_skip = x, d_skip = d;
  const Vec<D> g(0.0f, -0.001f, 0.0f);
  const std::int64_t fast_all = integrate<D>(x_all.data(), d_all.data(), w.data(), r.data(), n, g, 1.0f, 1);
  const std::int64_t fast_skip = integrate<D>(x_skip.data(), d_skip.data(), w.data(), r.data(), n, g, 1.0f, 1, nullptr,
                                              moving.data());
  CHECK(fast_all == fast_skip);
  CHECK(fast_all > 0);  // d = 0.3 > r: the moving ones count as fast
  CHECK(x_all == x_skip);
  CHECK(d_all == d_skip);
  CHECK(x_all != x);  // something moved
}
