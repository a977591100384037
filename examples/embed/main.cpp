// A pile of spheres poured into a box with a swinging rope, printed after two seconds,
// reading the contact events the engine fills after every frame.
#include <cstdio>
#include <vector>

#include <verletpp/world.h>

int main() {
  verletpp::WorldSettings settings;  // defaults: gravity -9.81 y, 10 substeps, 3 iterations
  settings.contact_events = true;
  verletpp::World2 world(settings);
  const std::uint32_t rubber = world.add_material({0.5f, 0.1f});

  const int n = 400;
  std::vector<float> positions, radii(n, 0.1f), inverse_masses(n, 1.0f);
  std::vector<std::uint32_t> materials(n, rubber);
  for (int i = 0; i < n; ++i) positions.insert(positions.end(), {-2.0f + 0.25f * (i % 16), 0.5f + 0.25f * (i / 16)});
  world.add_particles(n, positions.data(), radii.data(), inverse_masses.data(), materials.data());

  verletpp::Collider2D floor;
  floor.type = verletpp::ShapeType::Box;
  floor.center = {0.0f, -0.5f};
  floor.half_extents = {3.0f, 0.5f};
  floor.material = rubber;
  world.add_collider(floor);
  for (float x : {-3.5f, 3.5f}) {
    verletpp::Collider2D wall = floor;
    wall.center = {x, 4.0f};
    wall.half_extents = {0.5f, 4.5f};
    world.add_collider(wall);
  }

  // A rope of 12 links hanging from a kinematic anchor (inverse mass 0), swinging in.
  std::vector<float> rope, rope_radii(13, 0.05f), rope_w(13, 4.0f);
  std::vector<std::uint32_t> rope_materials(13, rubber);
  for (int k = 0; k <= 12; ++k) rope.insert(rope.end(), {-2.0f + 0.1f * k, 7.0f});
  rope_w[0] = 0.0f;
  const std::int64_t first = world.add_particles(13, rope.data(), rope_radii.data(), rope_w.data(), rope_materials.data());
  std::vector<std::int64_t> a, b;
  for (int k = 0; k < 12; ++k) a.push_back(first + k), b.push_back(first + k + 1);
  const std::vector<std::uint8_t> tether(12, 1);  // rope links: they resist stretching only
  verletpp::DistanceConstraintBatch links{12, a.data(), b.data()};
  links.tethers = tether.data();
  world.add_distance_constraints(links);

  std::size_t began = 0;
  for (int frame = 0; frame < 120; ++frame) {
    world.step(1.0f / 60.0f);
    began += world.contact_events().began.size() / 2;  // pairs that started touching this frame
  }
  const verletpp::ContactEvents<2>& events = world.contact_events();
  std::printf("%zu contacts now (%zu with colliders), %zu began over the run\n", events.size(),
              events.collider_size(), began);
  const float* x = world.particles().position.data();
  for (int i = 0; i < n; i += 100) std::printf("particle %d at (%.3f, %.3f)\n", i, x[2 * i], x[2 * i + 1]);
  std::printf("%lld contacts, state hash %016llx\n", static_cast<long long>(world.stats().contacts),
              static_cast<unsigned long long>(world.state_hash()));
  for (int i = 0; i < n; ++i)
    if (!(x[2 * i + 1] > -0.01f)) return 1;  // nothing fell through the floor
  return 0;
}
