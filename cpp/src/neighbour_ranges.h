#pragma once
// Which slots of the sorted particle array a particle of a cell must be tested against.
#include <cstdint>

#include "verletpp/broadphase_grid.h"

namespace verletpp {

/// A half-open range of slots in grid.sorted.
struct SlotRange {
  std::uint32_t begin, end;
};

/// The "forward half" of a cell's neighbourhood: cells after it in x-major order among the
/// 3^D - 1 neighbours, plus the rest of its own cell. Testing only forward neighbours visits
/// every pair once, and touches only this x column and the next, which is what lets the
/// collision stage run every other column in parallel. Neighbouring cells that are adjacent
/// in memory come out as one range: 2 ranges per cell in 2D, at most 5 in 3D.
template <int D> struct ForwardNeighbours {
  SlotRange range[5];
  int count = 0;
};

/// Ranges for cell (x, y[, z]) with linear index `cell`. range[0] covers the cell itself
/// (plus the next cell along the last axis); callers start it after the particle at hand.
template <int D>
inline ForwardNeighbours<D> forward_neighbours(const Grid<D>& grid, std::int64_t cell,
                                               const Eigen::Matrix<std::int64_t, D, 1>& at) {
  ForwardNeighbours<D> out;
  const std::uint32_t* begin = grid.cell_begin.data();
  auto add = [&](std::int64_t first_cell, std::int64_t last_cell) {
    out.range[out.count++] = SlotRange{begin[first_cell], begin[last_cell + 1]};
  };
  const std::int64_t last_axis = grid.dims[D - 1];
  const std::int64_t lo = at[D - 1] > 0 ? -1 : 0, hi = at[D - 1] + 1 < last_axis ? 1 : 0;
  add(cell, cell + hi);
  if constexpr (D == 2) {
    if (at[0] + 1 < grid.dims[0]) add(cell + last_axis + lo, cell + last_axis + hi);
  } else {
    const std::int64_t ny = grid.dims[1], nz = last_axis;
    if (at[1] + 1 < ny) add(cell + nz + lo, cell + nz + hi);
    if (at[0] + 1 < grid.dims[0]) {
      const std::int64_t next = cell + ny * nz;
      for (std::int64_t dy = (at[1] > 0 ? -1 : 0); dy <= (at[1] + 1 < ny ? 1 : 0); ++dy)
        add(next + dy * nz + lo, next + dy * nz + hi);
    }
  }
  return out;
}

/// Calls visit(cell, ranges) for every cell of x column `column`, in cell order.
template <int D, typename Visit>
inline void for_each_cell_in_column(const Grid<D>& grid, std::int64_t column, Visit&& visit) {
  Eigen::Matrix<std::int64_t, D, 1> at = Eigen::Matrix<std::int64_t, D, 1>::Zero();
  at[0] = column;
  std::int64_t cell = column * grid.cells_per_column();
  if constexpr (D == 2) {
    for (at[1] = 0; at[1] < grid.dims[1]; ++at[1], ++cell) visit(cell, forward_neighbours<D>(grid, cell, at));
  } else {
    for (at[1] = 0; at[1] < grid.dims[1]; ++at[1])
      for (at[2] = 0; at[2] < grid.dims[2]; ++at[2], ++cell) visit(cell, forward_neighbours<D>(grid, cell, at));
  }
}

/// Visits every forward pair (i, j) of one x column of cells, i before j in slot order.
template <int D, typename Visit>
inline void for_each_pair_in_column(const Grid<D>& grid, std::int64_t column, Visit&& visit) {
  for_each_cell_in_column<D>(grid, column, [&](std::int64_t cell, const ForwardNeighbours<D>& ranges) {
    const std::uint32_t end = grid.cell_begin[cell + 1];
    for (std::uint32_t i = grid.cell_begin[cell]; i < end; ++i) {
      for (std::uint32_t j = i + 1; j < ranges.range[0].end; ++j) visit(i, j);
      for (int r = 1; r < ranges.count; ++r)
        for (std::uint32_t j = ranges.range[r].begin; j < ranges.range[r].end; ++j) visit(i, j);
    }
  });
}

}  // namespace verletpp
