// A pile of spheres poured into a box, printed after two seconds.
#include <cstdio>
#include <vector>

#include <verletpp/world.h>

int main() {
  verletpp::World2 world;  // default settings: gravity -9.81 y, 8 substeps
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

  world.step(1.0f / 60.0f, 120);
  const float* x = world.particles().position.data();
  for (int i = 0; i < n; i += 100) std::printf("particle %d at (%.3f, %.3f)\n", i, x[2 * i], x[2 * i + 1]);
  std::printf("%lld contacts, state hash %016llx\n", static_cast<long long>(world.stats().contacts),
              static_cast<unsigned long long>(world.state_hash()));
  for (int i = 0; i < n; ++i)
    if (!(x[2 * i + 1] > -0.01f)) return 1;  // nothing fell through the floor
  return 0;
}
