// Stage 3: XPBD distance constraints.
#include "check.h"
#include "world_helpers.h"

using namespace verletpp;

TEST(chain_converges_to_rest_lengths) {
  WorldSettings s;
  s.gravity = {0, 0, 0};
  s.damping = 2.0f;  // the corrections give the links velocity; let it die out
  World<2> world(s);
  std::vector<float> x;
  for (int i = 0; i < 10; ++i) x.insert(x.end(), {0.3f * i + 0.05f * (i % 3), 0.02f * (i % 2)});
  test::add<2>(world, x, 0.05f);
  std::vector<std::int64_t> a, b;
  for (int i = 0; i < 9; ++i) a.push_back(i), b.push_back(i + 1);
  std::vector<float> rest(9, 0.5f);
  DistanceConstraintBatch chain{9, a.data(), b.data()};
  chain.rest_lengths = rest.data();
  world.add_distance_constraints(chain);
  world.step(1.0f / 60.0f, 240);
  const float* p = world.particles().position.data();
  for (int i = 0; i < 9; ++i) CHECK_NEAR(std::hypot(p[2 * i + 2] - p[2 * i], p[2 * i + 3] - p[2 * i + 1]), 0.5, 1e-4);
}

// A small swing of a rigid pendulum: period 2 pi sqrt(L / g) within 2%.
TEST(pendulum_period_matches_small_angle_formula) {
  WorldSettings s;
  s.substeps = 16;
  World<2> world(s);
  const float length = 1.0f, angle = 0.1f;
  const std::vector<float> x{0.0f, 0.0f, length * std::sin(angle), -length * std::cos(angle)};
  const std::vector<float> radii{0.01f, 0.01f}, w{0.0f, 1.0f};
  const std::vector<std::uint32_t> m{0, 0};
  world.add_particles(2, x.data(), radii.data(), w.data(), m.data());
  const std::int64_t a = 0, b = 1;
  DistanceConstraintBatch rod{1, &a, &b};
  rod.rest_lengths = &length;
  world.add_distance_constraints(rod);
  const float dt = 1.0f / 240.0f;
  std::vector<double> crossings;  // times of + to - crossings of x
  float last = world.particles().position[2];
  for (int f = 1; f < 240 * 10; ++f) {
    world.step(dt);
    const float now = world.particles().position[2];
    if (last > 0.0f && now <= 0.0f) crossings.push_back((f - 1 + last / (last - now)) * dt);
    last = now;
  }
  CHECK(crossings.size() >= 4);
  const double period = (crossings.back() - crossings.front()) / (crossings.size() - 1);
  const double expected = 2 * M_PI * std::sqrt(length / 9.81);
  CHECK_NEAR(period, expected, 0.02 * expected);
}

// XPBD compliance is inverse stiffness: a mass m hanging on it stretches by m g alpha.
// Rest 1 m, break strain 2.5%: alpha = 1e-3 stretches 0.98% (2% at the bounce) and holds;
// alpha = 2e-3 bounces to about 3.9% and must break in the first second.
static std::pair<int, float> hang(float compliance) {
  World<2> world;
  const std::vector<float> x{0.0f, 0.0f, 0.0f, -1.0f};
  const std::vector<float> radii{0.05f, 0.05f}, w{0.0f, 1.0f};
  const std::vector<std::uint32_t> m{0, 0};
  world.add_particles(2, x.data(), radii.data(), w.data(), m.data());
  const std::int64_t a = 0, b = 1;
  const float rest = 1.0f, strain = 0.025f;
  DistanceConstraintBatch link{1, &a, &b, &rest, &compliance, &strain};
  world.add_distance_constraints(link);
  int broken = 0;
  for (int f = 0; f < 60; ++f) {
    world.step(1.0f / 60.0f);
    broken += static_cast<int>(world.broken_constraints().size());
    if (!world.broken_constraints().empty()) CHECK(world.broken_constraints()[0].strain > strain);
  }
  return {broken, world.particles().position[3]};
}

TEST(compliant_constraint_stretches_by_m_g_alpha_and_holds) {
  const auto [broken, y] = hang(1e-3f);
  CHECK(broken == 0);
  CHECK_NEAR(-y, 1.0 + 9.81e-3, 0.01);  // oscillates about the static stretch, within its amplitude
}

TEST(overstrained_constraint_breaks_once_and_is_reported) {
  const auto [broken, y] = hang(2e-3f);
  CHECK(broken == 1);
  CHECK(y < -2.0f);  // it fell free after the break
}

// A hanging chain of n particles of mass m under a kinematic anchor: link k (from the top)
// carries the weight below it, (n - k) m g. Its tension is the XPBD multiplier over h^2.
static World<2> hanging_chain(int n, float mass, int substeps, float break_force) {
  WorldSettings s;
  s.substeps = substeps;
  World<2> world(s);
  std::vector<float> x, radii(n + 1, 0.05f), w(n + 1, 1.0f / mass);
  for (int i = 0; i <= n; ++i) x.insert(x.end(), {0.0f, -0.3f * i});
  w[0] = 0.0f;
  const std::vector<std::uint32_t> m(n + 1, 0);
  world.add_particles(n + 1, x.data(), radii.data(), w.data(), m.data());
  std::vector<std::int64_t> a, b;
  for (int i = 0; i < n; ++i) a.push_back(i), b.push_back(i + 1);
  const std::vector<float> force(n, break_force);
  DistanceConstraintBatch links{static_cast<std::size_t>(n), a.data(), b.data()};
  links.break_forces = force.data();
  world.add_distance_constraints(links);
  return world;
}

TEST(tension_of_a_hanging_chain_is_the_weight_below_each_link) {
  for (int substeps : {8, 16}) {
    World<2> world = hanging_chain(10, 2.0f, substeps, 0.0f);
    world.step(1.0f / 60.0f, 120);
    const std::vector<float>& tension = world.distance_constraints().tension;
    for (int k = 0; k < 10; ++k) CHECK_NEAR(tension[k], (10 - k) * 2.0 * 9.81, 0.01 * (10 - k) * 2.0 * 9.81);
  }
}

// Every link may carry 150 N; gravity ramps up, so the top link (10 kg below it) must break
// first, at g = 15 m/s^2, and alone: the rest of the chain falls free.
TEST(hanging_chain_breaks_by_force_at_its_top_link_at_the_closed_form_load) {
  for (int substeps : {8, 16}) {
    World<2> world = hanging_chain(10, 1.0f, substeps, 150.0f);
    WorldSettings s = world.settings();
    float g = 10.0f, g_at_break = 0.0f;
    std::int64_t first = -1;
    int breaks = 0;
    for (int f = 0; f < 600 && first < 0; ++f) {
      g += 0.01f;
      s.gravity = {0.0f, -g, 0.0f};
      world.set_settings(s);
      world.step(1.0f / 60.0f);
      if (!world.broken_constraints().empty()) {
        first = world.broken_constraints()[0].id, g_at_break = g;
        breaks = static_cast<int>(world.broken_constraints().size());
      }
    }
    CHECK(first == 0);
    CHECK(breaks == 1);
    CHECK_NEAR(g_at_break, 15.0, 0.02 * 15.0);
  }
}

TEST(break_force_must_be_finite_and_not_negative) {
  World<2> world = hanging_chain(2, 1.0f, 8, 0.0f);
  const std::int64_t a = 0, b = 2;
  const float bad = -1.0f;
  int thrown = 0;
  try {
    DistanceConstraintBatch link{1, &a, &b};
    link.break_forces = &bad;
    world.add_distance_constraints(link);
  } catch (const std::invalid_argument&) {
    ++thrown;
  }
  CHECK(thrown == 1);
  CHECK(world.distance_constraints().size() == 2);
}
