// The frame: `substeps` repetitions of the four stages. Nothing else lives here.
#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

#include "contact_solver.h"
#include "parallel.h"
#include "stage_clock.h"
#include "stages.h"
#include "validate.h"
#include "verletpp/world.h"

namespace verletpp {

template <int D> void World<D>::step(float dt, int frames) {
  require_frame_dt(dt);
  if (frames < 0) throw std::invalid_argument("frames must be >= 0, got " + std::to_string(frames));
  require_finite_motion();
  const float h = dt / static_cast<float>(settings_.substeps);
  // Displacements are velocity * h: keep the velocity when h changes.
  if (h != substep_dt_) {
    const float scale = h / substep_dt_;
    for (float& v : particles_.displacement) v *= scale;
    // Contact impulses are force * h^2.
    for (PairContact<D>& c : contacts_.pairs) {
      c.normal_impulse *= scale * scale;
      c.tangent_impulse *= scale * scale;
    }
    substep_dt_ = h;
    contacts_.keepable = false;  // its skins were for the old substep
  }
  const ParallelMinItemsScope parallel(settings_.parallel_min_items);
  try {
    step_frames(dt, frames);
  } catch (...) {
    motion_to_rows();  // a frame stopped by a throw leaves the rows current
    throw;
  }
}

template <int D> void World<D>::step_frames(float dt, int frames) {
  const float h = substep_dt_;
  for (int frame = 0; frame < frames; ++frame) {
    StageClock frame_clock;
    stats_ = FrameStats{};
    broken_.clear();
    if (begin_collider_frame(dt)) wake_all();  // a moving collider may carry anything
    begin_sleep_frame();
    if (!frozen()) {  // a world entirely asleep (and no kinematic particle moving) costs nothing
      for (int s = 0, search_at = 0; s < settings_.substeps; ++s) {
        place_colliders_for_substep(s, settings_.substeps);
        if (s == search_at) search_at = search_contacts(h, s);
        substep(h, s, search_at);
      }
      motion_to_rows();  // between frames the rows are the motion (users write them)
      end_sleep_frame(dt);
    }
    end_collider_frame();
    stats_.particles = static_cast<std::int64_t>(particles_.size());
    stats_.constraints = static_cast<std::int64_t>(constraints_.size());
    stats_.colliders = static_cast<std::int64_t>(colliders_.size());
    stats_.list_pairs = static_cast<std::int64_t>(contacts_.pairs.size());
    stats_.grid_cells = settings_.broadphase == Broadphase::Grid ? grid_.cell_count : 0;
    stats_.broken_constraints = static_cast<std::int64_t>(broken_.size());
    stats_.substeps = settings_.substeps;
    stats_.threads = thread_count();
    if (settings_.contact_events) update_contact_events();
    stats_.time.total_ms = frame_clock.lap();
  }
}

template <int D> int World<D>::search_contacts(float h, int s) {
  if (s > 0) release_sleepers();  // the list keeps sleepers' pairs (and their impulses)
  const bool kept = s == 0 && keep_contact_list(h);
  if (!kept) build_contact_list(h, settings_.substeps - s, s > 0);
  // The list leaves out what sleepers need only awake (their pairs with each other that
  // carry nothing, their collider contacts): the woken get a list of their own. A grid
  // search wakes them itself and goes on as that second search would.
  if ((kept || settings_.broadphase != Broadphase::Grid) && wake_touched_islands(contacts_.lifetime))
    build_contact_list(h, settings_.substeps - s, s > 0, /*wake=*/false);
  hold_sleepers();
  StageClock batching;
  form_batches<D>(contacts_, thread_count());
  find_constrained_slots();
  stats_.time.broadphase_ms += batching.lap();
  return s + contacts_.lifetime;
}

template <int D> void World<D>::find_constrained_slots() {
  constrained_slots_.clear();
  if (constraints_.size() == 0 || contacts_.identity_order) return;
  std::vector<std::uint8_t> constrained(particles_.size(), 0);
  constraints_.for_each_row([&](std::size_t row) { constrained[row] = 1; });
  auto add = [&](std::uint32_t k) {
    if (constrained[contacts_.rows[k]]) constrained_slots_.push_back(k);
  };
  if (contacts_.awake_slots.empty())
    for (std::uint32_t k = 0; k < contacts_.rows.size(); ++k) add(k);
  else
    for (std::uint32_t k : contacts_.awake_slots) add(k);
}

template <int D> ListReach World<D>::list_reach(float h, int substeps, bool same_frame) const {
  const Vec<3> g(settings_.gravity[0], settings_.gravity[1], settings_.gravity[2]);
  return ListReach{substeps, g.norm() * h * h, max_radius_, same_frame, settings_.collider_grid, sleepers_ > 0};
}

template <int D> bool World<D>::keep_contact_list(float h) {
  if (settings_.broadphase != Broadphase::Grid) return false;
  motion_to_rows();
  StageClock clock;
  const bool kept = verletpp::keep_contact_list<D>(contacts_, sorted_, particles_, colliders_,
                                                   list_reach(h, settings_.substeps, false), thread_count());
  if (kept) motion_at_ = MotionAt::Both;
  stats_.time.broadphase_ms += clock.lap();
  return kept;
}

template <int D> bool World<D>::patch_contact_list(float h, const OutrunCheck<D>& check, bool checked) {
  Particles<D>& p = particles_;
  // A list with nothing in it leaves the motion in rows: the check reads them there, and the
  // motion goes to slots, which a search of the patch reads, only when something is searched.
  const bool slots = !contacts_.identity_order;
  if (slots && motion_at_ == MotionAt::Rows) {
    const std::int64_t marked = check_outrun_by_rows<D>(contacts_, check, p.position.data(), p.inverse_mass.data(),
                                                        thread_count());
    checked = true;
    if (marked > 0 || !contacts_.patched_slots.empty()) {
      copy_motion<D>(contacts_, particles_, sorted_, MotionCopy::ToSlots, thread_count());
      motion_at_ = MotionAt::Slots;
    }
  }
  const std::int64_t added = verletpp::patch_contact_list<D>(
      contacts_, sorted_, slots ? &grid_ : nullptr, p, contact_context(h),
      slots ? sorted_.position.data() : p.position.data(), slots ? sorted_.inverse_mass.data() : p.inverse_mass.data(),
      slots ? sorted_.radius.data() : p.radius.data(),
      max_radius_, check, checked, thread_count());
  if (added < 0) return false;
  stats_.patched_pairs += added;
  return true;
}

template <int D> void World<D>::build_contact_list(float h, int substeps, bool same_frame, bool wake) {
  motion_to_rows();  // the build reads rows and copies what the passes read into slot order
  StageClock clock;
  const ContactContext context = contact_context(h);
  const ListReach reach = list_reach(h, substeps, same_frame);
  ++stats_.list_builds;
  if (settings_.broadphase == Broadphase::Grid)
    build_contact_list_grid<D>(contacts_, grid_, sorted_, particles_, colliders_, collider_grid_, context, reach,
                               settings_.cell_size, thread_count(),
                               wake ? WakeTouched<D>([this](const ContactList<D>& list) { return wake_touched_by_search(list); })
                                    : WakeTouched<D>());
  else
    build_contact_list_brute_force<D>(contacts_, sorted_, particles_, colliders_, context, reach);
  motion_at_ = contacts_.identity_order ? MotionAt::Rows : MotionAt::Both;
  stats_.time.broadphase_ms += clock.lap();
}

template <int D> void World<D>::substep(float h, int s, int& search_at) {
  const bool last = s + 1 == settings_.substeps;
  const int threads = thread_count();
  const ContactContext context = contact_context(h);
  Vec<D> gravity_h2;
  for (int k = 0; k < D; ++k) gravity_h2[k] = settings_.gravity[k] * (h * h);
  StageClock clock;

  // Where the motion is: in slots from the list's build until the constraints need rows.
  const bool in_slots = motion_at_ != MotionAt::Rows;
  Particles<D>& p = particles_;
  float* x = in_slots ? sorted_.position.data() : p.position.data();
  float* d = in_slots ? sorted_.displacement.data() : p.displacement.data();
  const float* w = in_slots ? sorted_.inverse_mass.data() : p.inverse_mass.data();
  const float* r = in_slots ? sorted_.radius.data() : p.radius.data();
  // The patch's check rides on the integration where that runs in slot order.
  OutrunCheck<D> check;
  const bool can_check = prepare_outrun_check<D>(contacts_, sorted_, p.size(), gravity_h2,
                                                 static_cast<std::int64_t>(stashed_inverse_mass_.size()), check);
  const bool by_slots = in_slots || contacts_.identity_order;  // x, d, w and r are by slot
  const bool checks = can_check && by_slots;
  // The sleepers' fours are flagged by slot: passed over where the motion is in slot order.
  const std::uint8_t* moving_fours = by_slots && !contacts_.awake_fours.empty() ? contacts_.awake_fours.data() : nullptr;
  const std::int64_t fast = integrate<D>(x, d, w, r, static_cast<std::int64_t>(p.size()), gravity_h2,
                                         std::exp(-settings_.damping * h), threads, checks ? &check : nullptr,
                                         moving_fours);
  motion_at_ = in_slots ? MotionAt::Slots : MotionAt::Rows;
  stats_.time.integrate_ms += clock.lap();

  if (fast > 0) {
    motion_to_rows();  // rare: the sweep walks rows
    sweep_fast_particles<D>(particles_, fast, context, max_radius_, settings_.continuous, threads);
    stats_.time.collide_particles_ms += clock.lap();
  }

  // The sweep moves particles after the check: the patch checks again then. A patch that
  // gives way leaves this substep to the list as it is and searches before the next one (a
  // search here, between integration and solve, let cloth sink 1.5% r into its collider).
  if (can_check) {
    if (!patch_contact_list(h, check, checks && fast == 0)) search_at = s + 1;
    stats_.time.broadphase_ms += clock.lap();
  }

  const float hertz = std::min(settings_.contact_hertz, 0.25f / h);
  SoftContact soft = SoftContact::make(hertz, settings_.contact_damping_ratio, h);
  soft.push_limit = context.push_limit;
  soft.restitution_threshold = context.restitution_threshold;
  soft.continuous = settings_.continuous;
  soft.bounces = std::any_of(contact_materials_.begin(), contact_materials_.end(),
                             [](const ContactMaterial& m) { return m.restitution != 0.0f; });
  // Relax after the constraints, so that it sees the positions the substep ends with.
  const bool constrained = constraints_.size() > 0;
  motion_to_slots();
  const ContactCounts counts = solve_contacts<D>(contacts_, particles_, sorted_, colliders_, soft,
                                                 constrained ? ContactPhase::Solve : ContactPhase::Whole, last, threads,
                                                 clock);
  stats_.contacts = counts.pairs;
  stats_.contacts_all_substeps += counts.pairs;
  stats_.collider_contacts = counts.colliders;
  stats_.time.collide_colliders_ms += counts.collider_ms;
  stats_.time.collide_particles_ms += counts.pair_ms;

  if (constrained) {
    // With the motion in slots, only the constrained particles' goes to rows and back: the
    // constraints read and write no other (a chain in a pile of spheres copies its links).
    const bool in_slots = motion_at_ != MotionAt::Rows && !contacts_.identity_order;
    if (in_slots && motion_at_ == MotionAt::Slots)
      copy_motion<D>(contacts_, particles_, sorted_, MotionCopy::ToRows, threads, &constrained_slots_);
    solve_constraints<D>(particles_, constraints_, colliders_, context, h, settings_.iterations, threads);
    remove_broken_constraints();
    stats_.time.solve_constraints_ms += clock.lap();
    if (in_slots) {
      copy_motion<D>(contacts_, particles_, sorted_, MotionCopy::ToSlots, threads, &constrained_slots_);
      motion_at_ = MotionAt::Slots;  // the relax writes there
    } else {
      motion_to_slots();
    }
    const ContactCounts relaxed =
        solve_contacts<D>(contacts_, particles_, sorted_, colliders_, soft, ContactPhase::Relax, last, threads, clock);
    stats_.time.collide_colliders_ms += relaxed.collider_ms;
    stats_.time.collide_particles_ms += relaxed.pair_ms;
  }
}

// Each for a pass that writes where the motion goes (the rows, or the slots), so the other
// copy is stale after it.
template <int D> void World<D>::motion_to_rows() {
  if (motion_at_ == MotionAt::Slots) copy_motion<D>(contacts_, particles_, sorted_, MotionCopy::ToRows, thread_count());
  motion_at_ = MotionAt::Rows;
}

// Nothing to solve (or a list in row order): the motion stays where it is.
template <int D> void World<D>::motion_to_slots() {
  if (contacts_.identity_order || (contacts_.pairs.empty() && contacts_.collider_contacts.empty())) return;
  if (motion_at_ == MotionAt::Rows) copy_motion<D>(contacts_, particles_, sorted_, MotionCopy::ToSlots, thread_count());
  motion_at_ = MotionAt::Slots;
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
template void World<2>::step_frames(float, int);
template void World<3>::step_frames(float, int);
template void World<2>::motion_to_rows();
template void World<3>::motion_to_rows();
template void World<2>::motion_to_slots();
template void World<3>::motion_to_slots();
template void World<2>::find_constrained_slots();
template void World<3>::find_constrained_slots();
template void World<2>::substep(float, int, int&);
template void World<3>::substep(float, int, int&);
template void World<2>::build_contact_list(float, int, bool, bool);
template void World<3>::build_contact_list(float, int, bool, bool);
template bool World<2>::keep_contact_list(float);
template bool World<3>::keep_contact_list(float);
template ListReach World<2>::list_reach(float, int, bool) const;
template ListReach World<3>::list_reach(float, int, bool) const;

}  // namespace verletpp
