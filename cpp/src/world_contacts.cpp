// The contact solver's carried impulses, in and out (saved worlds, copies).
#include <cmath>
#include <stdexcept>
#include <string>

#include "validate.h"
#include "verletpp/world.h"

namespace verletpp {

template <int D> typename World<D>::ContactImpulses World<D>::contact_impulses() const {
  ContactImpulses out;
  const double inverse_h2 = 1.0 / (double(substep_dt_) * double(substep_dt_));
  const std::vector<std::int32_t>& id_of_row = particles_.ids.ids();
  for (const PairContact<D>& c : contacts_.pairs) {
    if (c.normal_impulse <= 0.0f) continue;
    out.a.push_back(id_of_row[contacts_.rows[c.a]]);
    out.b.push_back(id_of_row[contacts_.rows[c.b]]);
    out.normal.push_back(double(c.normal_impulse) * inverse_h2);
    for (int k = 0; k < D; ++k) out.tangent.push_back(double(c.tangent_impulse[k]) * inverse_h2);
  }
  return out;
}

template <int D>
void World<D>::set_contact_impulses(std::size_t count, const std::int64_t* a, const std::int64_t* b,
                                    const double* normal, const double* tangent) {
  std::vector<std::uint32_t> rows_a(count), rows_b(count);
  for (std::size_t k = 0; k < count; ++k) {
    rows_a[k] = static_cast<std::uint32_t>(particle_row(a[k], "a", k));
    rows_b[k] = static_cast<std::uint32_t>(particle_row(b[k], "b", k));
    if (rows_a[k] == rows_b[k]) throw std::invalid_argument(element("b", k) + " must differ from a");
    if (!std::isfinite(normal[k]) || normal[k] < 0.0)
      throw std::invalid_argument(element("normal", k) + " must be finite and >= 0, got " + std::to_string(normal[k]));
    for (int c = 0; c < D; ++c)
      if (!std::isfinite(tangent[k * D + c])) throw std::invalid_argument(element("tangent", k) + " must be finite");
  }
  const double h2 = double(substep_dt_) * double(substep_dt_);
  std::vector<PairContact<D>> carried;
  for (std::size_t k = 0; k < count; ++k) {
    PairContact<D> c{};
    const bool flip = rows_a[k] > rows_b[k];
    c.a = flip ? rows_b[k] : rows_a[k];
    c.b = flip ? rows_a[k] : rows_b[k];
    c.normal_impulse = static_cast<float>(normal[k] * h2);
    for (int i = 0; i < D; ++i) c.tangent_impulse[i] = static_cast<float>((flip ? -1.0 : 1.0) * tangent[k * D + i] * h2);
    carried.push_back(c);
  }
  contacts_.carry(particles_.size(), std::move(carried));
  wake_all();  // an edit may move what sleeps
}

template World<2>::ContactImpulses World<2>::contact_impulses() const;
template World<3>::ContactImpulses World<3>::contact_impulses() const;
template void World<2>::set_contact_impulses(std::size_t, const std::int64_t*, const std::int64_t*, const double*,
                                             const double*);
template void World<3>::set_contact_impulses(std::size_t, const std::int64_t*, const std::int64_t*, const double*,
                                             const double*);

}  // namespace verletpp
