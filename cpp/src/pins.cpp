// Pins: adding, moving and removing them, and their XPBD pass in stage 3.
#include <stdexcept>

#include "constraint_passes.h"
#include "snapshot_checks.h"
#include "validate.h"
#include "verletpp/world.h"

namespace verletpp {

template <int D>
std::int64_t World<D>::add_pins(std::size_t count, const std::int64_t* ids, const float* targets, const float* compliances) {
  std::vector<std::int32_t> rows(count);
  for (std::size_t k = 0; k < count; ++k) {
    rows[k] = static_cast<std::int32_t>(particle_row(ids[k], "ids", k));
    for (int c = 0; c < D; ++c) require_coordinate(targets[k * D + c], element("targets", k));
    require_compliance(compliances[k], element("compliance", k));
  }
  Pins<D>& pins = constraints_.pins;
  pins.particle.insert(pins.particle.end(), rows.begin(), rows.end());
  pins.target.insert(pins.target.end(), targets, targets + count * D);
  pins.compliance.insert(pins.compliance.end(), compliances, compliances + count);
  pins.lambda.resize(pins.size(), 0.0f);
  wake_all();  // an edit may move what sleeps
  return pins.ids.append(count);
}

template <int D> void World<D>::set_pin_targets(const std::int64_t* pin_ids, std::size_t count, const float* targets) {
  std::vector<std::int64_t> rows(count);
  for (std::size_t k = 0; k < count; ++k) {
    rows[k] = constraints_.pins.ids.index_of(pin_ids[k]);
    if (rows[k] < 0) throw std::out_of_range(element("pin_ids", k) + ": no pin with id " + std::to_string(pin_ids[k]));
    for (int c = 0; c < D; ++c) require_coordinate(targets[k * D + c], element("targets", k));
  }
  for (std::size_t k = 0; k < count; ++k)
    for (int c = 0; c < D; ++c) constraints_.pins.target[rows[k] * D + c] = targets[k * D + c];
  wake_all();  // an edit may move what sleeps
}

template <int D> void World<D>::remove_pins(const std::int64_t* pin_ids, std::size_t count) {
  constraints_.pins.remove_rows(keep_all_but(constraints_.pins.ids, pin_ids, count, "pin_ids", "pin"));
  wake_all();  // an edit may move what sleeps
}

template <int D> void Pins<D>::remove_rows(const std::vector<bool>& keep) {
  const std::vector<std::int64_t> remap = ids.compact(keep);
  compact_rows(particle, remap);
  compact_rows(target, remap, D);
  compact_rows(compliance, remap);
  compact_rows(lambda, remap);
}

template <int D> void Pins<D>::follow_particles(const std::vector<std::int64_t>& remap) {
  std::vector<bool> keep(size());
  for (std::size_t k = 0; k < size(); ++k) keep[k] = remap_rows(&particle[k], 1, remap);
  remove_rows(keep);
}

// A pin is a distance-0 constraint to a fixed point: C = |x - target|, with
// dlambda = (-C - alpha~ lambda) / (w + alpha~), alpha~ = compliance / h^2.
template <int D> void solve_pins_pass(Particles<D>& p, Pins<D>& pins, float inverse_h2) {
  for (std::size_t k = 0; k < pins.size(); ++k) {
    const std::size_t i = pins.particle[k];
    const float w = p.inverse_mass[i], alpha = pins.compliance[k] * inverse_h2;
    if (w + alpha <= 0.0f) continue;
    const Vec<D> delta = row<D>(p.position.data(), i) - row<D>(pins.target.data(), k);
    const float length = delta.norm();
    if (length <= 0.0f) continue;
    const float dlambda = (-length - alpha * pins.lambda[k]) / (w + alpha);
    pins.lambda[k] += dlambda;
    move_particle<D>(p, i, (w * dlambda / length) * delta);
  }
}

template <int D> void Pins<D>::check_snapshot_layout(std::size_t particles) const {
  using namespace snapshot;
  require_size(compliance, particle.size(), "pin compliance");
  require_rows(particle, particles, "a pin");
  require_ids(ids, particle.size(), "pins");
  require_all(compliance, finite_at_least_0, "pin compliance");
}

template <int D> void Pins<D>::check_snapshot_state(const Pins& state) const {
  snapshot::require_size(state.target, size() * D, "pin target");
  snapshot::require_all(state.target, snapshot::finite, "pin target");
}

#define VERLETPP_INSTANTIATE(D)                                                                           \
  template struct Pins<D>;                                                                                \
  template std::int64_t World<D>::add_pins(std::size_t, const std::int64_t*, const float*, const float*); \
  template void World<D>::set_pin_targets(const std::int64_t*, std::size_t, const float*);                \
  template void World<D>::remove_pins(const std::int64_t*, std::size_t);                                  \
  template void solve_pins_pass<D>(Particles<D>&, Pins<D>&, float);
VERLETPP_INSTANTIATE(2)
VERLETPP_INSTANTIATE(3)
#undef VERLETPP_INSTANTIATE

}  // namespace verletpp
