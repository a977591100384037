// Building the colliders' broadphase grid (collider_grid.h).
#include "verletpp/collider_grid.h"

#include <cmath>

namespace verletpp {
namespace {

/// A collider spanning more cells than this goes to the `everywhere` list instead.
constexpr std::int64_t kMaxCellsPerCollider = 64;

}  // namespace

template <int D> void ColliderGrid<D>::build(const std::vector<Collider<D>>& colliders) {
  active = colliders.size() >= kMinColliders;
  stale = false;
  everywhere.clear();
  entries.clear();
  begin.assign(1, 0);
  if (!active) return;
  // The grown bounds of each; empty ones (an intersection that is nowhere) touch nothing.
  std::vector<Vec<D>> lo(colliders.size()), hi(colliders.size());
  std::vector<float> extents;
  Vec<D> region_lo = Vec<D>::Constant(std::numeric_limits<float>::infinity()), region_hi = -region_lo;
  std::vector<std::uint32_t> binned;
  for (std::uint32_t i = 0; i < colliders.size(); ++i) {
    const Collider<D>& c = colliders[i];
    lo[i] = c.bounds_min.array() - c.sweep, hi[i] = c.bounds_max.array() + c.sweep;
    if ((lo[i].array() > hi[i].array()).any()) continue;
    if (!lo[i].allFinite() || !hi[i].allFinite()) {
      everywhere.push_back(i);
      continue;
    }
    binned.push_back(i);
    extents.push_back((hi[i] - lo[i]).maxCoeff());
    region_lo = region_lo.cwiseMin(lo[i]), region_hi = region_hi.cwiseMax(hi[i]);
  }
  if (binned.empty()) {
    dims.fill(1), origin.setZero(), cell = 1.0f;
    begin.assign(2, 0);
    return;
  }
  // Cells about as big as a typical collider, and not many more cells than colliders.
  std::nth_element(extents.begin(), extents.begin() + extents.size() / 2, extents.end());
  const Vec<D> span = (region_hi - region_lo).cwiseMax(1e-6f);
  float volume = 1.0f;
  for (int k = 0; k < D; ++k) volume *= span[k];
  cell = std::max({extents[extents.size() / 2], std::pow(volume / (4.0f * binned.size()), 1.0f / D), 1e-6f});
  for (;;) {
    std::int64_t total = 1;
    for (int k = 0; k < D; ++k) {
      dims[k] = std::max<std::int64_t>(1, static_cast<std::int64_t>(std::ceil(span[k] / cell)));
      total *= dims[k];
    }
    if (total <= 8 * static_cast<std::int64_t>(binned.size()) + 64) break;
    cell *= 1.5f;
  }
  origin = region_lo;
  auto cell_range = [&](std::uint32_t i, std::array<std::int64_t, D>& a, std::array<std::int64_t, D>& b) {
    std::int64_t count = 1;
    for (int k = 0; k < D; ++k) {
      a[k] = std::clamp<std::int64_t>(static_cast<std::int64_t>(std::floor((lo[i][k] - origin[k]) / cell)), 0, dims[k] - 1);
      b[k] = std::clamp<std::int64_t>(static_cast<std::int64_t>(std::floor((hi[i][k] - origin[k]) / cell)), 0, dims[k] - 1);
      count *= b[k] - a[k] + 1;
    }
    return count;
  };
  // Each binned collider's cells, twice: counting, then filling in ascending index order.
  auto each_cell = [&](std::uint32_t i, auto&& visit) {
    std::array<std::int64_t, D> a{}, b{};
    cell_range(i, a, b);
    std::array<std::int64_t, D> c = a;
    for (;;) {
      std::int64_t at = 0;
      for (int k = D - 1; k >= 0; --k) at = at * dims[k] + c[k];
      visit(at);
      int k = 0;
      for (; k < D; ++k) {
        if (++c[k] <= b[k]) break;
        c[k] = a[k];
      }
      if (k == D) return;
    }
  };
  std::int64_t total = 1;
  for (int k = 0; k < D; ++k) total *= dims[k];
  begin.assign(static_cast<std::size_t>(total) + 1, 0);
  std::vector<std::uint32_t> big;
  for (std::uint32_t i : binned) {
    std::array<std::int64_t, D> a{}, b{};
    if (cell_range(i, a, b) > kMaxCellsPerCollider) {
      big.push_back(i);
      continue;
    }
    each_cell(i, [&](std::int64_t at) { ++begin[at + 1]; });
  }
  for (std::int64_t c = 0; c < total; ++c) begin[c + 1] += begin[c];
  entries.resize(begin[total]);
  std::vector<std::uint32_t> fill(begin.begin(), begin.end() - 1);
  std::size_t next_big = 0;
  for (std::uint32_t i : binned) {
    if (next_big < big.size() && big[next_big] == i) {
      ++next_big;
      continue;
    }
    each_cell(i, [&](std::int64_t at) { entries[fill[at]++] = i; });
  }
  everywhere.insert(everywhere.end(), big.begin(), big.end());
  std::sort(everywhere.begin(), everywhere.end());
}

template struct ColliderGrid<2>;
template struct ColliderGrid<3>;

}  // namespace verletpp
