// Stage 2: pair separation closed forms, grid against brute force, thread invariance.
#include <algorithm>

#include <cmath>

#include "check.h"
#include "world_helpers.h"

using namespace verletpp;

namespace {

WorldSettings no_gravity() {
  WorldSettings s;
  s.gravity = {0.0f, 0.0f, 0.0f};
  s.substeps = 1;
  return s;
}

/// The overlap an isolated pair at rest keeps after `substeps` substeps of length h at the
/// default contact settings. The soft step pushes it out by mass_scale * min(bias_rate *
/// depth, max_push_speed * h) per substep, and the relax leaves it no speed, so nothing
/// else carries over: with omega = 2 pi (0.25 / h), zeta = 10, a1 = 2 zeta + h omega,
/// bias_rate = h omega / a1 and mass_scale = a2 / (1 + a2), a2 = h omega a1 (Box2D's soft
/// constraint coefficients).
double soft_overlap_after(double depth, double h, int substeps) {
  const double omega = 2.0 * 3.14159265358979 * 0.25 / h, a1 = 20.0 + h * omega, a2 = h * omega * a1;
  const double rate = h * omega / a1, mass_scale = a2 / (1.0 + a2);
  for (int k = 0; k < substeps; ++k) depth -= mass_scale * std::min(rate * depth, 3.0 * h);
  return depth;
}

}  // namespace

TEST(overlapping_pair_is_pushed_apart_softly_with_centre_of_mass_fixed) {
  for (float wb : {1.0f, 0.25f, 0.0f}) {
    World<2> world(no_gravity());
    const std::vector<float> xa{0.0f, 0.0f}, xb{0.3f, 0.1f};
    test::add<2>(world, xa, 0.5f, 1.0f);
    test::add<2>(world, xb, 0.5f, wb);
    const float ma = 1.0f;
    const double com0 = wb > 0 ? (ma * 0.0 + 0.3 / wb) / (ma + 1 / wb) : 0.3;
    world.step(1.0f / 60.0f, 30);
    const float* p = world.particles().position.data();
    const double dist = std::hypot(p[2] - p[0], p[3] - p[1]);
    CHECK_NEAR(1.0 - dist, soft_overlap_after(1.0 - std::hypot(0.3, 0.1), 1.0 / 60.0, 30), 1e-5);
    const double com = wb > 0 ? (ma * p[0] + p[2] / wb) / (ma + 1 / wb) : p[2];
    CHECK_NEAR(com, com0, 1e-6);
    if (wb == 0.0f) {
      CHECK(p[2] == 0.3f);
      CHECK(p[3] == 0.1f);
    }
  }
}

TEST(coincident_particles_separate_deterministically) {
  std::uint64_t first_hash = 0;
  for (int run = 0; run < 2; ++run) {
    World<3> world(no_gravity());
    const std::vector<float> x{1.0f, 2.0f, 3.0f, 1.0f, 2.0f, 3.0f};
    test::add<3>(world, x, 0.5f);
    world.step(1.0f / 60.0f);
    const float* p = world.particles().position.data();
    double d2 = 0;
    for (int k = 0; k < 3; ++k) {
      CHECK(std::isfinite(p[k]) && std::isfinite(p[3 + k]));
      d2 += (p[k] - p[3 + k]) * (p[k] - p[3 + k]);
    }
    CHECK_NEAR(1.0 - std::sqrt(d2), soft_overlap_after(1.0, 1.0 / 60.0, 1), 1e-6);
    if (run == 0) first_hash = world.state_hash();
    else CHECK(world.state_hash() == first_hash);
  }
}

template <int D> void check_grid_matches_brute_force(unsigned seed) {
  World<D> world;
  test::add_random<D>(world, 600, D == 2 ? 6.0f : 3.0f, 0.25f, seed);
  const auto grid = world.find_contacts(Broadphase::Grid);
  const auto brute = world.find_contacts(Broadphase::BruteForce);
  CHECK(!grid.empty());
  CHECK(grid == brute);
}

TEST(grid_finds_the_same_contacts_as_brute_force_2d) {
  for (unsigned seed : {1u, 2u, 3u}) check_grid_matches_brute_force<2>(seed);
}
TEST(grid_finds_the_same_contacts_as_brute_force_3d) {
  for (unsigned seed : {4u, 5u}) check_grid_matches_brute_force<3>(seed);
}

template <int D> std::uint64_t pile_hash(int threads, int frames, int n = 6000, int parallel_min_items = 1) {
  WorldSettings s;
  s.threads = threads;
  s.parallel_min_items = parallel_min_items;  // 1: every parallel path runs, whatever the wait policy
  World<D> world(s);
  const float scale = std::pow(n / 6000.0f, 1.0f / D);  // the same density at any n
  test::add_random<D>(world, n, (D == 2 ? 20.0f : 6.0f) * scale, 0.2f, 7);
  Collider<D> floor;
  floor.type = ShapeType::HalfPlane;
  floor.center = Vec<D>::Zero();
  // Below the particles at any n (a fixed floor cut through the middle of a large world,
  // and the half under it, pushed out at once, piled up in a line: 5M contacts, 80 s).
  floor.center[1] = -21.0f * scale;
  world.add_collider(floor);
  world.step(1.0f / 60.0f, frames);
  return world.state_hash();
}

TEST(one_and_two_threads_give_the_same_bits_2d) { CHECK(pile_hash<2>(1, 60) == pile_hash<2>(2, 60)); }
TEST(one_and_three_threads_give_the_same_bits_3d) { CHECK(pile_hash<3>(1, 30) == pile_hash<3>(3, 30)); }
// With the automatic sizes: large enough that every loop runs in parallel (the largest
// automatic size is 8192 items, parallel.h), with room for it to grow.
TEST(one_and_two_threads_give_the_same_bits_with_automatic_sizes) {
  CHECK(pile_hash<2>(1, 2, 270000, 0) == pile_hash<2>(2, 2, 270000, 0));
}
