#pragma once
// Small builders shared by the C++ tests.
#include <random>
#include <vector>

#include "verletpp/world.h"

namespace test {

template <int D>
std::int64_t add(verletpp::World<D>& world, const std::vector<float>& positions, float radius, float inverse_mass = 1.0f,
                 std::uint32_t material = 0) {
  const std::size_t n = positions.size() / D;
  std::vector<float> radii(n, radius), w(n, inverse_mass);
  std::vector<std::uint32_t> m(n, material);
  return world.add_particles(n, positions.data(), radii.data(), w.data(), m.data());
}

/// n particles with radii in [0.5, 1] r, uniformly in [-extent, extent]^D, some exactly on
/// cell borders (multiples of the cell edge) and at negative coordinates.
template <int D>
void add_random(verletpp::World<D>& world, int n, float extent, float r, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(-extent, extent), ur(0.5f * r, r);
  std::vector<float> x(n * D), radii(n), w(n, 1.0f);
  std::vector<std::uint32_t> m(n, 0);
  for (int i = 0; i < n; ++i) {
    radii[i] = ur(rng);
    for (int k = 0; k < D; ++k) x[i * D + k] = (i % 5 == 0) ? std::round(u(rng) / (2 * r)) * (2 * r) : u(rng);
  }
  world.add_particles(n, x.data(), radii.data(), w.data(), m.data());
}

}  // namespace test
