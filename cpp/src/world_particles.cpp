// Adding, removing and editing particles.
#include <algorithm>
#include <atomic>
#include <cmath>
#include <stdexcept>
#include <string>

#include "parallel.h"
#include "stages.h"
#include "validate.h"
#include "verletpp/world.h"

namespace verletpp {

template <int D>
std::int64_t World<D>::add_particles(std::size_t count, const float* positions, const float* radii,
                                     const float* inverse_masses, const std::uint32_t* materials,
                                     const double* velocities) {
  for (std::size_t i = 0; i < count; ++i) {
    for (int k = 0; k < D; ++k) require_coordinate(positions[i * D + k], element("positions", i));
    require_positive(radii[i], element("radius", i));
    require_coordinate(radii[i], element("radius", i));
    require_finite_at_least(inverse_masses[i], 0.0f, element("inverse_mass", i));
    if (materials[i] >= materials_.size())
      throw std::invalid_argument(element("material", i) + " must name an existing material (0.." +
                                  std::to_string(materials_.size() - 1) + "), got " + std::to_string(materials[i]));
    if (velocities)
      for (int k = 0; k < D; ++k) require_speed(velocities[i * D + k], element("velocities", i));
  }
  Particles<D>& p = particles_;
  p.position.insert(p.position.end(), positions, positions + count * D);
  const std::size_t first = p.displacement.size();
  p.displacement.resize(first + count * D, 0.0f);
  if (velocities)
    for (std::size_t k = 0; k < count * D; ++k)
      p.displacement[first + k] = static_cast<float>(velocities[k] * double(substep_dt_));
  p.radius.insert(p.radius.end(), radii, radii + count);
  p.inverse_mass.insert(p.inverse_mass.end(), inverse_masses, inverse_masses + count);
  p.material.insert(p.material.end(), materials, materials + count);
  p.collision_group.resize(p.radius.size(), 1u);
  p.collision_mask.resize(p.radius.size(), ~0u);
  p.has_exclusions.resize(p.radius.size(), 0);
  p.bullet.resize(p.radius.size(), 0);
  p.slow_time.resize(p.radius.size(), 0.0f);
  p.asleep.resize(p.radius.size(), 0);
  for (std::size_t i = 0; i < count; ++i) max_radius_ = std::max(max_radius_, radii[i]);
  forget_frame_start();
  return p.ids.append(count);
}

template <int D> std::size_t World<D>::particle_row(std::int64_t id, const char* argument) const {
  const std::int64_t row = particles_.ids.index_of(id);
  if (row < 0) throw std::out_of_range(std::string(argument) + ": no particle with id " + std::to_string(id));
  return static_cast<std::size_t>(row);
}

template <int D> std::size_t World<D>::particle_row(std::int64_t id, const char* argument, std::size_t index) const {
  const std::int64_t row = particles_.ids.index_of(id);
  if (row < 0) throw std::out_of_range(element(argument, index) + ": no particle with id " + std::to_string(id));
  return static_cast<std::size_t>(row);
}

template <int D> void World<D>::remove_particles(const std::int64_t* ids, std::size_t count) {
  std::vector<bool> keep(particles_.size(), true);
  for (std::size_t k = 0; k < count; ++k) keep[particle_row(ids[k], "ids", k)] = false;
  Particles<D>& p = particles_;
  const std::vector<std::int64_t> remap = p.ids.compact(keep);
  contacts_.clear();  // its impulses are keyed by row
  compact_rows(p.position, remap, D);
  compact_rows(p.displacement, remap, D);
  compact_rows(p.radius, remap);
  compact_rows(p.inverse_mass, remap);
  compact_rows(p.material, remap);
  compact_rows(p.collision_group, remap);
  compact_rows(p.collision_mask, remap);
  compact_rows(p.has_exclusions, remap);
  compact_rows(p.bullet, remap);
  compact_rows(p.slow_time, remap);
  compact_rows(p.asleep, remap);
  forget_frame_start();
  wake_all();
  max_radius_ = p.radius.empty() ? 0.0f : *std::max_element(p.radius.begin(), p.radius.end());
  const std::size_t pairs = constraints_.shapes.exclusions.size();
  constraints_.follow_particles(remap, particles_);
  if (constraints_.shapes.exclusions.size() != pairs) rebuild_excluded();  // a group went with its pairs
}

template <int D> void World<D>::get_velocities(float* out) const {
  const float inverse_h = 1.0f / substep_dt_;
  for (std::size_t k = 0; k < particles_.displacement.size(); ++k) out[k] = particles_.displacement[k] * inverse_h;
}

template <int D> void World<D>::set_velocities(const std::int64_t* ids, std::size_t count, const double* velocities) {
  std::vector<std::size_t> rows(count);
  for (std::size_t k = 0; k < count; ++k) {
    rows[k] = particle_row(ids[k], "ids", k);
    for (int c = 0; c < D; ++c) require_speed(velocities[k * D + c], element("velocities", k));
  }
  wake_all();
  for (std::size_t k = 0; k < count; ++k)
    for (int c = 0; c < D; ++c)
      particles_.displacement[rows[k] * D + c] = static_cast<float>(velocities[k * D + c] * double(substep_dt_));
}

template <int D>
void World<D>::set_collision_filter(const std::int64_t* ids, std::size_t count, const std::uint32_t* group,
                                    const std::uint32_t* mask) {
  std::vector<std::size_t> rows(count);
  for (std::size_t k = 0; k < count; ++k) rows[k] = particle_row(ids[k], "ids", k);
  for (std::size_t k = 0; k < count; ++k) {
    particles_.collision_group[rows[k]] = group[k];
    particles_.collision_mask[rows[k]] = mask[k];
  }
  wake_all();  // an edit may move what sleeps
}

template <int D> void World<D>::set_bullets(const std::int64_t* ids, std::size_t count, const std::uint8_t* bullet) {
  std::vector<std::size_t> rows(count);
  for (std::size_t k = 0; k < count; ++k) rows[k] = particle_row(ids[k], "ids", k);
  for (std::size_t k = 0; k < count; ++k) particles_.bullet[rows[k]] = bullet[k] ? 1 : 0;
}

template <int D> void World<D>::refresh_previous_positions() {
  Particles<D>& p = particles_;
  p.previous_position.resize(p.position.size());
  for (std::size_t k = 0; k < p.position.size(); ++k) p.previous_position[k] = p.position[k] - p.displacement[k];
}

// A non-finite position (written through a view, say) has no grid cell: refuse it before
// anything moves, naming the particle. O(N D) compares, once per call, not per substep:
// first a branch-free scan (vectorised, in blocks on the threads: at 100k particles a loop
// that tests and branches took 0.3 ms a frame on one thread), then, only where it failed,
// the first bad value found again for the message.
template <int D> void World<D>::require_finite_motion(bool velocities) const {
  const float* x = particles_.position.data();
  const float* d = particles_.displacement.data();
  const float max_displacement = kMaxSpeed * substep_dt_;
  const int check_velocities = velocities;  // a query reads none
  const std::int64_t values = static_cast<std::int64_t>(particles_.size()) * D;
  constexpr std::int64_t kBlock = 8192;
  std::atomic<bool> any_bad{false};
  parallel_for((values + kBlock - 1) / kBlock, thread_count(), [&](std::int64_t b) {
    int bad = 0;
    for (std::int64_t i = b * kBlock, end = std::min(values, i + kBlock); i < end; ++i) {
      // Negated comparisons: NaN fails them too.
      const int position_bad = !(std::abs(x[i]) <= kMaxCoordinate), velocity_bad = !(std::abs(d[i]) <= max_displacement);
      bad |= position_bad | (velocity_bad & check_velocities);
    }
    if (bad) any_bad.store(true, std::memory_order_relaxed);
  }, /*min_items=*/4);
  if (!any_bad.load(std::memory_order_relaxed)) return;
  for (std::int64_t i = 0; i < values; ++i) {
    const bool position_ok = std::abs(x[i]) <= kMaxCoordinate;
    const bool velocity_ok = !velocities || std::abs(d[i]) <= max_displacement;
    if (!position_ok || !velocity_ok)
      throw std::invalid_argument(std::string(position_ok ? "velocity" : "position") + " of particle " +
                                  std::to_string(particles_.ids.id_of(i / D)) + " is not finite or out of range (" +
                                  std::to_string(position_ok ? d[i] / substep_dt_ : x[i]) + "; at most " +
                                  number(position_ok ? kMaxSpeed : kMaxCoordinate) + "): set a value in range first");
  }
}

template <int D>
std::vector<std::pair<std::int64_t, std::int64_t>> World<D>::find_contacts(Broadphase method) {
  require_finite_motion();
  const ParallelMinItemsScope parallel(settings_.parallel_min_items);
  const ContactContext context = contact_context(substep_dt_);
  if (method == Broadphase::BruteForce) return find_contacts_brute_force<D>(particles_, context);
  // A grid of its own: the world's belongs to the contact list, which a later frame may keep.
  Grid<D> grid;
  build_grid<D>(grid, particles_.position.data(), particles_.size(), 2.0f * max_radius_, settings_.cell_size,
                thread_count());
  return find_contacts_grid<D>(particles_, grid, context);
}

#define VERLETPP_INSTANTIATE(D)                                                                                 \
  template std::int64_t World<D>::add_particles(std::size_t, const float*, const float*, const float*,          \
                                                const std::uint32_t*, const double*);                            \
  template std::size_t World<D>::particle_row(std::int64_t, const char*) const;                                 \
  template std::size_t World<D>::particle_row(std::int64_t, const char*, std::size_t) const;                    \
  template void World<D>::remove_particles(const std::int64_t*, std::size_t);                                   \
  template void World<D>::get_velocities(float*) const;                                                         \
  template void World<D>::set_velocities(const std::int64_t*, std::size_t, const double*);                      \
  template void World<D>::set_collision_filter(const std::int64_t*, std::size_t, const std::uint32_t*,          \
                                               const std::uint32_t*);                                           \
  template void World<D>::set_bullets(const std::int64_t*, std::size_t, const std::uint8_t*);                   \
  template void World<D>::refresh_previous_positions();                                                         \
  template void World<D>::require_finite_motion(bool) const;                                                        \
  template std::vector<std::pair<std::int64_t, std::int64_t>> World<D>::find_contacts(Broadphase);
VERLETPP_INSTANTIATE(2)
VERLETPP_INSTANTIATE(3)
#undef VERLETPP_INSTANTIATE

}  // namespace verletpp
