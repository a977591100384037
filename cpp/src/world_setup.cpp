// World construction, settings and materials.
#include <cmath>
#include <stdexcept>
#include <string>
#include <string_view>

#include "parallel.h"
#include "validate.h"
#include "verletpp/world.h"

namespace verletpp {

template <int D> World<D>::World(const WorldSettings& settings) : settings_(settings) {
  settings_.validate();
  materials_.push_back(Material{});
  rebuild_contact_materials();
  substep_dt_ = (1.0f / 60.0f) / static_cast<float>(settings_.substeps);
}

template <int D> void World<D>::set_settings(const WorldSettings& settings) {
  settings.validate();
  // Settings that change no result (threads) or only what is reported (events) keep the
  // contact list, so that turning them on mid-run leaves the motion's bits as they were.
  bool list_neutral = true;
  for_each_setting([&](const char* name, auto field) {
    const std::string_view n(name);
    if (n != "threads" && n != "parallel_min_items" && n != "contact_events" && !(settings.*field == settings_.*field))
      list_neutral = false;
  });
  const bool keepable = contacts_.keepable;
  settings_ = settings;
  wake_all();  // an edit may move what sleeps
  if (list_neutral) contacts_.keepable = keepable;
}

template <int D> int World<D>::thread_count() const {
  return settings_.threads > 0 ? settings_.threads : available_threads();
}

namespace {
void require_material(const Material& material) {
  require_finite_at_least(material.friction, 0.0f, "friction");
  require(std::isfinite(material.restitution) && material.restitution >= 0.0f && material.restitution <= 1.0f,
          "restitution must be in [0, 1], got " + number(material.restitution));
}
}  // namespace

template <int D> std::uint32_t World<D>::add_material(const Material& material) {
  require_material(material);
  materials_.push_back(material);
  rebuild_contact_materials();
  return static_cast<std::uint32_t>(materials_.size() - 1);
}

template <int D> void World<D>::set_material(std::size_t index, const Material& material) {
  if (index >= materials_.size())
    throw std::out_of_range("material " + std::to_string(index) + " does not exist (" + std::to_string(materials_.size()) + " materials)");
  require_material(material);
  materials_[index] = material;
  rebuild_contact_materials();
  wake_all();  // an edit may move what sleeps
}

// Mixing rules (as Box2D): friction is the geometric mean, so a frictionless side makes a
// frictionless contact; restitution is the maximum, so one bouncy side bounces.
template <int D> void World<D>::rebuild_contact_materials() {
  contacts_.keepable = false;  // its pairs hold the old materials
  const std::size_t m = materials_.size();
  contact_materials_.resize(m * m);
  for (std::size_t a = 0; a < m; ++a)
    for (std::size_t b = 0; b < m; ++b)
      contact_materials_[a * m + b] = ContactMaterial{std::sqrt(materials_[a].friction * materials_[b].friction),
                                                      std::max(materials_[a].restitution, materials_[b].restitution)};
}

#define VERLETPP_INSTANTIATE(D)                                   \
  template World<D>::World(const WorldSettings&);                 \
  template void World<D>::set_settings(const WorldSettings&);     \
  template int World<D>::thread_count() const;                    \
  template std::uint32_t World<D>::add_material(const Material&); \
  template void World<D>::set_material(std::size_t, const Material&); \
  template void World<D>::rebuild_contact_materials();
VERLETPP_INSTANTIATE(2)
VERLETPP_INSTANTIATE(3)
#undef VERLETPP_INSTANTIATE

}  // namespace verletpp
