// The frame: `substeps` repetitions of the four stages. Nothing else lives here.
#include <chrono>
#include <cmath>
#include <stdexcept>
#include <string>

#include "parallel.h"
#include "stages.h"
#include "verletpp/world.h"

namespace verletpp {
namespace {

using Clock = std::chrono::steady_clock;

double elapsed_ms(Clock::time_point& since) {
  const Clock::time_point now = Clock::now();
  const double ms = std::chrono::duration<double, std::milli>(now - since).count();
  since = now;
  return ms;
}

}  // namespace

template <int D> void World<D>::step(float dt, int frames) {
  if (!std::isfinite(dt) || dt <= 0.0f) throw std::invalid_argument("dt must be a finite number > 0, got " + std::to_string(dt));
  if (frames < 0) throw std::invalid_argument("frames must be >= 0, got " + std::to_string(frames));
  require_finite_motion();
  const float h = dt / static_cast<float>(settings_.substeps);
  // Displacements are velocity * h: keep the velocity when h changes.
  if (h != substep_dt_) {
    const float scale = h / substep_dt_;
    for (float& v : particles_.displacement) v *= scale;
    substep_dt_ = h;
  }
  const ParallelMinItemsScope parallel(settings_.parallel_min_items);
  for (int frame = 0; frame < frames; ++frame) {
    const Clock::time_point start = Clock::now();
    stats_ = FrameStats{};
    broken_.clear();
    for (int s = 0; s < settings_.substeps; ++s) substep(h);
    stats_.particles = static_cast<std::int64_t>(particles_.size());
    stats_.constraints = static_cast<std::int64_t>(constraints_.size());
    stats_.colliders = static_cast<std::int64_t>(colliders_.size());
    stats_.grid_cells = settings_.broadphase == Broadphase::Grid ? grid_.cell_count : 0;
    stats_.broken_constraints = static_cast<std::int64_t>(broken_.size());
    stats_.substeps = settings_.substeps;
    stats_.threads = thread_count();
    if (settings_.contact_events) update_contact_events();
    stats_.time.total_ms = std::chrono::duration<double, std::milli>(Clock::now() - start).count();
  }
}

template <int D> void World<D>::substep(float h) {
  const int threads = thread_count();
  const ContactContext context = contact_context(h);
  Vec<D> gravity;
  for (int k = 0; k < D; ++k) gravity[k] = settings_.gravity[k];
  Clock::time_point t = Clock::now();

  integrate<D>(particles_, gravity * (h * h), std::exp(-settings_.damping * h), threads);
  stats_.time.integrate_ms += elapsed_ms(t);

  std::int64_t contacts = 0;
  if (settings_.broadphase == Broadphase::Grid) {
    build_grid<D>(grid_, particles_.position.data(), particles_.size(), 2.0f * max_radius_, settings_.cell_size,
                  threads);
    stats_.time.broadphase_ms += elapsed_ms(t);
    contacts = collide_particles_grid<D>(particles_, grid_, sorted_, context, threads);
  } else {
    contacts = collide_particles_brute_force<D>(particles_, context);
  }
  stats_.contacts = contacts;
  stats_.contacts_all_substeps += contacts;
  stats_.time.collide_particles_ms += elapsed_ms(t);

  solve_constraints<D>(particles_, constraints_, colliders_, context, h, settings_.iterations, threads);
  remove_broken_constraints();
  stats_.time.solve_constraints_ms += elapsed_ms(t);

  stats_.collider_contacts = collide_colliders<D>(particles_, colliders_, context, threads);
  stats_.time.collide_colliders_ms += elapsed_ms(t);
}

// Speeds become displacements per substep of length h.
template <int D> ContactContext World<D>::contact_context(float h) const {
  return ContactContext{contact_materials_.data(), static_cast<std::uint32_t>(materials_.size()),
                        settings_.restitution_threshold * h, settings_.max_push_speed * h,
                        excluded_.data(), excluded_.size(), particles_.ids.ids().data()};
}

template ContactContext World<2>::contact_context(float) const;
template ContactContext World<3>::contact_context(float) const;
template void World<2>::step(float, int);
template void World<3>::step(float, int);
template void World<2>::substep(float);
template void World<3>::substep(float);

}  // namespace verletpp
