#pragma once
/// Uniform grid broadphase, rebuilt with a counting sort when the contact list is.
#include <cstdint>
#include <vector>

#include "verletpp/math.h"

namespace verletpp {

/// Cells cover the particles' bounding box, so particles anywhere (no preset bounds)
/// collide correctly. The cell edge is at least the largest diameter, so every
/// overlapping pair lies in the same or in adjacent cells. Cells are numbered x-major
/// (x slowest), so one x column of cells is one contiguous range of sorted particles:
/// the collision stage colours columns even/odd to run them in parallel.
template <int D> struct Grid {
  Vec<D> origin = Vec<D>::Zero();
  float inverse_cell = 1.0f;
  float cell_size = 1.0f;
  Eigen::Matrix<std::int32_t, D, 1> dims = Eigen::Matrix<std::int32_t, D, 1>::Ones();
  std::int64_t cell_count = 1;

  std::vector<std::uint32_t> cell_begin;   // cell -> first slot in `sorted` (cell_count + 1)
  std::vector<std::uint32_t> sorted;       // slot -> particle row, by cell then row (a contact list's build takes it)
  std::vector<std::uint32_t> thread_counts;

  /// Cells per column of cells along x (the colouring unit of the collision stage).
  std::int64_t cells_per_column() const { return cell_count / dims[0]; }
  /// The first slot of x column `column`; column dims[0] gives the slot count.
  std::uint32_t column_begin(std::int64_t column) const { return cell_begin[column * cells_per_column()]; }
};

/// What the contact passes read, copied into grid order at the list's build so that they
/// read contiguous memory; position and displacement stay current here while the substeps
/// need no rows (World::motion_at_). Materials and filters are read by row, at the build.
template <int D> struct SortedParticles {
  std::vector<float> position, displacement, radius, inverse_mass, skin, collider_skin;
  std::vector<float> origin;      // the positions at the build, which a kept list's skins are measured from
  std::vector<float> frame_skin;  // the pair skin this frame's motion needs, without the room to drift
  std::vector<float> frame_origin;  // the positions when the list was built or kept this frame
  std::vector<float> frame_motion;  // the displacements then: each particle's path this frame
  /// How far a slot may stray from its path this frame before the patch searches it again:
  /// the margin where some pair of it is parked by the paths (park_out_of_reach), infinite
  /// where none is.
  std::vector<float> path_margin;
};

/// Sorts particles into cells. `min_cell_size` is the smallest correct edge (largest
/// diameter); `requested` overrides it when larger. The cell count is capped near 2N
/// (by growing the cell) so that a few far-away particles cannot blow up memory.
template <int D>
void build_grid(Grid<D>& grid, const float* position, std::size_t count, float min_cell_size,
                float requested, int threads);

}  // namespace verletpp
