// Distance constraints (links, ropes, springs): adding them (with their checks), removing
// them, the XPBD pass of stage 3 with damping and tension, and breaking.
#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "colouring.h"
#include "constraint_passes.h"
#include "lanes.h"
#include "snapshot_checks.h"
#include "validate.h"
#include "verletpp/world.h"

namespace verletpp {

template <int D> std::int64_t World<D>::add_distance_constraints(const DistanceConstraintBatch& batch) {
  const std::size_t count = batch.count;
  const std::int64_t *a = batch.a, *b = batch.b;
  const float *rest_lengths = batch.rest_lengths, *compliances = batch.compliances;
  const float *break_strains = batch.break_strains, *break_forces = batch.break_forces, *dampings = batch.dampings;
  const std::uint8_t* tethers = batch.tethers;
  std::vector<std::int32_t> rows_a(count), rows_b(count);
  for (std::size_t k = 0; k < count; ++k) {
    rows_a[k] = static_cast<std::int32_t>(particle_row(a[k], "a", k));
    rows_b[k] = static_cast<std::int32_t>(particle_row(b[k], "b", k));
    require(rows_a[k] != rows_b[k], "constraint " + std::to_string(k) + " joins particle " + std::to_string(a[k]) + " to itself");
    if (rest_lengths) require_finite_at_least(rest_lengths[k], 0.0f, element("rest_length", k));
    if (rest_lengths) require_coordinate(rest_lengths[k], element("rest_length", k));
    if (compliances) require_compliance(compliances[k], element("compliance", k));
    if (break_strains) require_finite_at_least(break_strains[k], 0.0f, element("break_strain", k));
    if (break_forces) require_finite_at_least(break_forces[k], 0.0f, element("break_force", k));
    if (dampings) require_finite_at_least(dampings[k], 0.0f, element("damping", k));
    if (tethers && tethers[k] > 1) throw std::invalid_argument(element("tether", k) + " must be 0 (rigid) or 1 (rope)");
  }
  DistanceConstraints& c = constraints_.distance;
  for (std::size_t k = 0; k < count; ++k) {
    c.a.push_back(rows_a[k]);
    c.b.push_back(rows_b[k]);
    c.rest_length.push_back(rest_lengths ? rest_lengths[k]
                                         : (row<D>(particles_.position.data(), rows_a[k]) -
                                            row<D>(particles_.position.data(), rows_b[k])).norm());
    c.compliance.push_back(compliances ? compliances[k] : 0.0f);
    c.break_strain.push_back(break_strains ? break_strains[k] : 0.0f);
    c.break_force.push_back(break_forces ? break_forces[k] : 0.0f);
    c.tension.push_back(0.0f);
    c.damping.push_back(dampings ? dampings[k] : 0.0f);
    c.tether.push_back(tethers ? tethers[k] : 0);
  }
  c.solve_order.dirty = true;
  wake_all();  // an edit may move what sleeps
  return c.ids.append(count);
}

template <int D> void World<D>::remove_distance_constraints(const std::int64_t* ids, std::size_t count) {
  constraints_.remove_distance_rows(keep_all_but(constraints_.distance.ids, ids, count, "ids", "distance constraint"));
  wake_all();  // an edit may move what sleeps
}

void DistanceConstraints::remove_rows(const std::vector<bool>& keep) {
  const std::vector<std::int64_t> remap = ids.compact(keep);
  for (auto* rows : {&a, &b}) compact_rows(*rows, remap);
  for (auto* values : {&rest_length, &compliance, &break_strain, &break_force, &tension, &damping})
    compact_rows(*values, remap);
  compact_rows(tether, remap);
  solve_order.dirty = true;
}

void DistanceConstraints::follow_particles(const std::vector<std::int64_t>& remap) {
  std::vector<bool> keep(size());
  for (std::size_t k = 0; k < size(); ++k) keep[k] = remap_rows(&a[k], 1, remap) & remap_rows(&b[k], 1, remap);
  remove_rows(keep);
}

namespace {

// One XPBD projection. With C = |x_a - x_b| - L and alpha~ = compliance / h^2,
//   dlambda = (-C - alpha~ lambda) / (w_a + w_b + alpha~),
//   x_a += w_a dlambda n, x_b -= w_b dlambda n.
// Positions and displacements move together (x_prev is untouched, as in Verlet).
template <int D>
inline void project(Particles<D>& p, DistanceConstraints::Packed& c, float inverse_h2) {
  const std::size_t a = static_cast<std::size_t>(c.a), b = static_cast<std::size_t>(c.b);
  const float wa = p.inverse_mass[a], wb = p.inverse_mass[b];
  const float alpha = c.compliance * inverse_h2;
  const float denominator = wa + wb + alpha;
  if (denominator <= 0.0f) return;  // two kinematic ends, rigid
  const Vec<D> delta = row<D>(p.position.data(), a) - row<D>(p.position.data(), b);
  const float length = delta.norm();
  // Coincident ends have no direction: use the fixed one rather than dividing by zero.
  const Vec<D> n = length > 0.0f ? Vec<D>(delta / length) : fallback_normal<D>();
  const float violation = length - c.rest_length;
  if (c.tether && violation <= 0.0f) return;  // a slack rope pulls nothing
  const float dlambda = (-violation - alpha * c.lambda) / denominator;
  c.lambda += dlambda;
  const Vec<D> step = dlambda * n;
  move_particle<D>(p, a, wa * step);
  move_particle<D>(p, b, -wb * step);
}

// project() for four rows of one colour (no particle in common), lane l being row l: each
// lane computes what project() does, so the bits are the same.
template <int D>
inline void project_four(Particles<D>& p, DistanceConstraints::Packed* c, float inverse_h2) {
  std::uint32_t a[4], b[4];
  for (int l = 0; l < 4; ++l) a[l] = static_cast<std::uint32_t>(c[l].a), b[l] = static_cast<std::uint32_t>(c[l].b);
  const float* w = p.inverse_mass.data();
  const Lanes wa = lanes_of([&](int l) VERLETPP_ALWAYS_INLINE_LAMBDA { return w[a[l]]; });
  const Lanes wb = lanes_of([&](int l) VERLETPP_ALWAYS_INLINE_LAMBDA { return w[b[l]]; });
  const Lanes alpha = lanes_of([&](int l) VERLETPP_ALWAYS_INLINE_LAMBDA { return c[l].compliance; }) * Lanes::all(inverse_h2);
  const Lanes denominator = wa + wb + alpha;
  const Lanes zero = Lanes::all(0.0f);
  Lanes xa[D], xb[D], delta[D], n[D];
  load_rows<D>(p.position.data(), a, xa);
  load_rows<D>(p.position.data(), b, xb);
  for (int k = 0; k < D; ++k) delta[k] = xa[k] - xb[k];
  const Lanes length = sqrt(dot<D>(delta, delta));
  const Mask apart = length > zero;
  const Vec<D> fallback = fallback_normal<D>();
  for (int k = 0; k < D; ++k) n[k] = select(apart, delta[k] / length, Lanes::all(fallback[k]));
  const Lanes violation = length - lanes_of([&](int l) VERLETPP_ALWAYS_INLINE_LAMBDA { return c[l].rest_length; });
  const Mask tethered = lanes_of([&](int l) VERLETPP_ALWAYS_INLINE_LAMBDA { return c[l].tether ? 1.0f : 0.0f; }) > zero;
  // project()'s early returns: two kinematic ends, and a slack rope.
  const Mask stays = (zero >= denominator) | (tethered & (zero >= violation));
  const int lanes = stays.bits() ^ 0xF;
  if (lanes == 0) return;
  const Lanes lambda = lanes_of([&](int l) VERLETPP_ALWAYS_INLINE_LAMBDA { return c[l].lambda; });
  const Lanes dlambda = (-violation - alpha * lambda) / denominator;
  float updated[4];
  (lambda + dlambda).store(updated);
  for (int l = 0; l < 4; ++l)
    if (lanes >> l & 1) c[l].lambda = updated[l];
  Lanes step_a[D], step_b[D];
  for (int k = 0; k < D; ++k) {
    const Lanes step = dlambda * n[k];
    step_a[k] = wa * step;
    step_b[k] = wb * step;  // project() adds (-w_b) step: the same bits as subtracting w_b step
  }
  // Positions and displacements move together (move_particle).
  auto move = [&](float* field, Lanes (&va)[D], Lanes (&vb)[D]) VERLETPP_ALWAYS_INLINE_LAMBDA {
    for (int k = 0; k < D; ++k) {
      va[k] = select(stays, va[k], va[k] + step_a[k]);
      vb[k] = select(stays, vb[k], vb[k] - step_b[k]);
    }
    store_rows<D>(field, a, va);
    store_rows<D>(field, b, vb);
  };
  move(p.position.data(), xa, xb);
  Lanes da[D], db[D];
  load_rows<D>(p.displacement.data(), a, da);
  load_rows<D>(p.displacement.data(), b, db);
  move(p.displacement.data(), da, db);
}

// Damping removes a fraction min(1, damping h) of the relative speed along each damped
// constraint once per substep, in row order (serial: damped constraints are few).
template <int D> void damp(Particles<D>& p, const DistanceConstraints& c, float h) {
  for (std::size_t k = 0; k < c.size(); ++k) {
    if (c.damping[k] <= 0.0f) continue;
    const std::size_t a = c.a[k], b = c.b[k];
    const float wa = p.inverse_mass[a], wb = p.inverse_mass[b];
    if (wa + wb <= 0.0f) continue;
    const Vec<D> delta = row<D>(p.position.data(), a) - row<D>(p.position.data(), b);
    const float length = delta.norm();
    if (length <= 0.0f) continue;
    const Vec<D> n = delta / length;
    auto da = row<D>(p.displacement.data(), a);
    auto db = row<D>(p.displacement.data(), b);
    const float along = (da - db).dot(n) * std::min(1.0f, c.damping[k] * h) / (wa + wb);
    da -= (wa * along) * n;
    db += (wb * along) * n;
  }
}

}  // namespace

// Colours the rows and lays them out packed in solve order when they changed; zeroes the
// multipliers either way.
void begin_distance_solve(DistanceConstraints& c, std::size_t particle_count) {
  if (c.solve_order.dirty) {
    colour_rows(c.solve_order, c.size(), 2, particle_count,
                [&](std::size_t k, int j) { return static_cast<std::size_t>(j == 0 ? c.a[k] : c.b[k]); });
    c.packed.resize(c.size());
    for (std::size_t s = 0; s < c.size(); ++s) {
      const std::size_t k = static_cast<std::size_t>(c.solve_order.order[s]);
      c.packed[s] = {c.a[k], c.b[k], c.rest_length[k], c.compliance[k], c.tether[k], 0.0f};
    }
  }
  for (DistanceConstraints::Packed& packed : c.packed) packed.lambda = 0.0f;
}

template <int D> void solve_distance_pass(Particles<D>& p, DistanceConstraints& c, float inverse_h2, int threads) {
  for_each_coloured_four(
      c.solve_order, threads, [&](std::int64_t s) { project_four<D>(p, &c.packed[s], inverse_h2); },
      [&](std::int64_t s) { project<D>(p, c.packed[s], inverse_h2); });
}

// The force a link transmits is its multiplier over h^2 (lambda < 0 pulls the ends
// together). One substep's value rings after a load changes, because a few Gauss-Seidel
// passes have not carried it along the structure yet (a chain released at rest shows about
// +50% on its top link, at 8 and at 16 substeps); averaged over the last ~frame (time constant
// kTensionTimeConstant) it is the load, and breaks happen at the same load for any substep count.
template <int D> void end_distance_solve(Particles<D>& p, DistanceConstraints& c, float h) {
  damp<D>(p, c, h);
  const float inverse_h2 = 1.0f / (h * h);
  const float blend = 1.0f - std::exp(-h / kTensionTimeConstant);
  for (std::size_t s = 0; s < c.packed.size(); ++s) {
    float& tension = c.tension[static_cast<std::size_t>(c.solve_order.order[s])];
    tension += blend * (-c.packed[s].lambda * inverse_h2 - tension);
  }
}

namespace {

// (row, strain) of the rows strained past their break_strain or pulled past their
// break_force (by the tension of the last solve), rows ascending.
template <int D>
std::vector<std::pair<std::int64_t, float>> constraints_to_break(const Particles<D>& particles,
                                                                 const DistanceConstraints& constraints) {
  std::vector<std::pair<std::int64_t, float>> broken;
  for (std::size_t k = 0; k < constraints.size(); ++k) {
    const float strain_limit = constraints.break_strain[k], force_limit = constraints.break_force[k];
    if (strain_limit <= 0.0f && force_limit <= 0.0f) continue;
    const float length = (row<D>(particles.position.data(), constraints.a[k]) -
                          row<D>(particles.position.data(), constraints.b[k])).norm();
    const float rest = constraints.rest_length[k];
    const float strain = rest > 0.0f ? std::abs(length - rest) / rest : 0.0f;
    const bool overstrained = strain_limit > 0.0f && rest > 0.0f && strain > strain_limit;
    const bool overloaded = force_limit > 0.0f && constraints.tension[k] > force_limit;
    if (overstrained || overloaded) broken.emplace_back(static_cast<std::int64_t>(k), strain);
  }
  return broken;
}

}  // namespace

template <int D> void World<D>::remove_broken_constraints() {
  const std::vector<std::pair<std::int64_t, float>> broken = constraints_to_break<D>(particles_, constraints_.distance);
  if (broken.empty()) return;
  std::vector<bool> keep(constraints_.distance.size(), true);
  for (const auto& [k, strain] : broken) {
    broken_.push_back(BrokenConstraint{constraints_.distance.ids.id_of(static_cast<std::size_t>(k)), strain});
    keep[static_cast<std::size_t>(k)] = false;
  }
  constraints_.remove_distance_rows(keep);
}

void DistanceConstraints::check_snapshot_layout(std::size_t particles) const {
  using namespace snapshot;
  const std::size_t m = a.size();
  require_size(b, m, "distance b"), require_size(rest_length, m, "rest_length");
  require_size(compliance, m, "compliance"), require_size(break_strain, m, "break_strain");
  require_size(break_force, m, "break_force"), require_size(damping, m, "damping");
  require_size(tether, m, "tether");
  require_rows(a, particles, "a distance constraint"), require_rows(b, particles, "a distance constraint");
  for (std::size_t k = 0; k < m; ++k)
    if (a[k] == b[k]) fail("a distance constraint joins a particle to itself");
  require_ids(ids, m, "distance constraints");
  for (std::uint8_t t : tether)
    if (t > 1) fail("a distance constraint's tether is out of range");
  for (const auto* values : {&rest_length, &compliance, &break_strain, &break_force, &damping})
    require_all(*values, finite_at_least_0, "a distance constraint");
}

void DistanceConstraints::check_snapshot_state(const DistanceConstraints& state) const {
  snapshot::require_size(state.tension, size(), "tension");
  snapshot::require_all(state.tension, snapshot::finite, "tension");
}

#define VERLETPP_INSTANTIATE(D)                                                                                   \
  template std::int64_t World<D>::add_distance_constraints(const DistanceConstraintBatch&);                     \
  template void World<D>::remove_distance_constraints(const std::int64_t*, std::size_t);                          \
  template void World<D>::remove_broken_constraints();                                                            \
  template void solve_distance_pass<D>(Particles<D>&, DistanceConstraints&, float, int);                          \
  template void end_distance_solve<D>(Particles<D>&, DistanceConstraints&, float);
VERLETPP_INSTANTIATE(2)
VERLETPP_INSTANTIATE(3)
#undef VERLETPP_INSTANTIATE

}  // namespace verletpp
