// Stage 4: every SDF against its closed form and its own central differences.
#include <random>

#include "check.h"
#include "world_helpers.h"

using namespace verletpp;

namespace {

template <int D> std::vector<Collider<D>> one_of_each() {
  std::vector<Collider<D>> out;
  Collider<D> c;
  c.type = ShapeType::Box;
  c.center.setConstant(0.5f);
  c.half_extents.setConstant(1.0f);
  c.half_extents[0] = 2.0f;
  out.push_back(c);
  c.type = ShapeType::OrientedBox;
  c.rotation = Mat<D>::Identity();
  const float a = 0.4f;
  c.rotation(0, 0) = std::cos(a), c.rotation(0, 1) = -std::sin(a);
  c.rotation(1, 0) = std::sin(a), c.rotation(1, 1) = std::cos(a);
  out.push_back(c);
  c = Collider<D>{};
  c.type = ShapeType::Sphere;
  c.center.setConstant(-0.5f);
  c.radius = 1.5f;
  out.push_back(c);
  c.type = ShapeType::Capsule;
  c.axis_end.setConstant(1.0f);
  c.radius = 0.5f;
  out.push_back(c);
  c = Collider<D>{};
  c.type = ShapeType::HalfPlane;
  c.normal.setConstant(1.0f);
  c.normal.normalize();
  out.push_back(c);
  for (auto& k : out) validate_collider<D>(k);
  return out;
}

}  // namespace

template <int D> void check_gradients() {
  std::mt19937 rng(11);
  std::uniform_real_distribution<float> u(-4.0f, 4.0f);
  for (const Collider<D>& c : one_of_each<D>()) {
    const auto sdf = [&](const Vec<D>& p) { return distance<D>(c, p); };
    int compared = 0;
    for (int s = 0; s < 400; ++s) {
      Vec<D> p;
      for (int k = 0; k < D; ++k) p[k] = u(rng);
      const Vec<D> g = gradient<D>(c, p);
      CHECK_NEAR(g.norm(), 1.0, 1e-5);
      // Central differences are only meaningful away from the SDF's creases.
      const Vec<D> numeric = central_difference_gradient<D>(sdf, p, 1e-3f);
      const float crease = std::abs(central_difference_gradient<D>(sdf, p, 2e-2f).dot(numeric) - 1.0f);
      if (crease > 1e-4f) continue;
      ++compared;
      CHECK_NEAR((g - numeric).norm(), 0.0, 5e-3);
    }
    CHECK(compared > 300);
  }
}

TEST(analytic_gradients_match_central_differences_2d) { check_gradients<2>(); }
TEST(analytic_gradients_match_central_differences_3d) { check_gradients<3>(); }

TEST(sdfs_match_closed_forms) {
  const auto shapes = one_of_each<2>();
  const Vec<2> p(4.0f, 0.5f);
  CHECK_NEAR(distance<2>(shapes[0], p), 4.0 - 2.5, 1e-6);                         // box, outside the +x face
  CHECK_NEAR(distance<2>(shapes[0], Vec<2>(0.5f, 0.6f)), -0.9, 1e-6);             // box, inside
  CHECK_NEAR(distance<2>(shapes[2], Vec<2>(2.5f, 3.5f)), 5.0 - 1.5, 1e-5);        // circle
  CHECK_NEAR(distance<2>(shapes[3], Vec<2>(2.0f, 1.0f)), 1.0 - 0.5, 1e-6);        // capsule, past the end
  CHECK_NEAR(distance<2>(shapes[4], Vec<2>(1.0f, 1.0f)), std::sqrt(2.0), 1e-6);   // half-plane
  const Vec<2> local(2.0f, 0.0f);                                                 // oriented box: rotate a point
  const Vec<2> world_point = shapes[1].center + shapes[1].rotation * Vec<2>(2.7f, 0.0f);
  CHECK_NEAR(distance<2>(shapes[1], world_point), 0.7, 1e-5);
  (void)local;
}

template <int D> void check_push_out() {
  for (const Collider<D>& shape : one_of_each<D>()) {
    WorldSettings s;
    s.gravity = {0, 0, 0};
    s.substeps = 1;
    World<D> world(s);
    world.add_collider(shape);
    // Off every medial axis, where a single push along the gradient is exact.
    Vec<D> offset = Vec<D>::Zero();
    offset[0] = 0.1f, offset[1] = 0.3f;
    Vec<D> inside = shape.center + offset;
    if (shape.type == ShapeType::HalfPlane) inside = -0.1f * shape.normal;
    if (shape.type == ShapeType::Capsule) inside = 0.5f * (shape.center + shape.axis_end) + 0.1f * offset;
    std::vector<float> x(inside.data(), inside.data() + D);
    test::add<D>(world, x, 0.2f);
    world.step(1.0f / 60.0f);
    const Vec<D> p = row<D>(world.particles().position.data(), 0);
    CHECK_NEAR(distance<D>(shape, p), 0.2, 2e-5);
  }
}

TEST(particles_inside_are_pushed_to_touching_2d) { check_push_out<2>(); }
TEST(particles_inside_are_pushed_to_touching_3d) { check_push_out<3>(); }

TEST(resting_particle_does_not_sink_into_a_box) {
  World<2> world;
  Collider<2> box;
  box.center = Vec<2>(0.0f, -0.5f);
  box.half_extents = Vec<2>(5.0f, 0.5f);
  world.add_collider(box);
  const std::vector<float> x{0.0f, 0.25f};
  test::add<2>(world, x, 0.25f);
  world.step(1.0f / 60.0f, 600);
  CHECK_NEAR(world.particles().position[1], 0.25, 1e-5);
}
