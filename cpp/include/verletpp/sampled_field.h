#pragma once
/// A signed distance field sampled on a regular grid of nodes (a voxel level, an image mask,
/// a rasterised polygon), read back by bilinear / trilinear interpolation.
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <limits>
#include <vector>

#include "verletpp/math.h"

namespace verletpp {

/// Node (i0, i1[, i2]) lies at origin + cell_size * (i0, i1[, i2]); values are stored in C
/// order (the last axis fastest), as numpy lays out an array of shape `dims`.
///
/// Outside the grid the field is the value at the nearest grid point plus the distance to it,
/// an upper bound that grows away from the grid; keep a border of empty nodes at least a
/// particle's diameter wide round anything solid (the constructors add one).
///
/// A field built from an occupancy mask keeps the mask (`solid`), so that a region can be
/// edited at run time; its distances are clamped to +-band, which is what makes an edit
/// local: only nodes within `band` of the edited box change, and they depend only on the mask
/// within 2 band of it.
template <int D> struct SampledField {
  std::array<std::int64_t, D> dims{};
  Vec<D> origin = Vec<D>::Zero();
  float cell_size = 1.0f;
  float band = std::numeric_limits<float>::infinity();
  /// Passes of a [1 2 1] / 4 filter along each axis over a mask's distances: they round off
  /// the mask's staircase (a circle's normals near its surface: median error 9 -> 3.8 degrees at 2 passes).
  std::int32_t smoothing = 0;
  std::vector<float> values;
  std::vector<std::uint8_t> solid;  // 1 = inside; empty when the field was given as distances

  std::int64_t node_count() const {
    std::int64_t n = 1;
    for (std::int64_t d : dims) n *= d;
    return n;
  }
  std::int64_t index(const std::array<std::int64_t, D>& node) const {
    std::int64_t at = 0;
    for (int k = 0; k < D; ++k) at = at * dims[k] + node[k];
    return at;
  }
  Vec<D> upper_corner() const {
    Vec<D> upper;
    for (int k = 0; k < D; ++k) upper[k] = origin[k] + cell_size * static_cast<float>(dims[k] - 1);
    return upper;
  }

  /// The interpolated value at p and its (unnormalised) gradient, the interpolant's own.
  float sample(const Vec<D>& p, Vec<D>* gradient) const {
    const Vec<D> lower = origin, upper = upper_corner();
    const Vec<D> q = p.cwiseMax(lower).cwiseMin(upper);
    std::array<std::int64_t, D> base{};
    Vec<D> t;
    for (int k = 0; k < D; ++k) {
      const float u = (q[k] - origin[k]) / cell_size;
      base[k] = std::clamp(static_cast<std::int64_t>(std::floor(u)), std::int64_t{0}, dims[k] - 2);
      t[k] = std::clamp(u - static_cast<float>(base[k]), 0.0f, 1.0f);
    }
    float value = 0.0f;
    Vec<D> slope = Vec<D>::Zero();
    for (int corner = 0; corner < (1 << D); ++corner) {
      std::array<std::int64_t, D> node = base;
      float weight = 1.0f;
      Vec<D> weight_slope = Vec<D>::Ones();
      for (int k = 0; k < D; ++k) {
        const bool high = (corner >> k) & 1;
        node[k] += high;
        const float w = high ? t[k] : 1.0f - t[k];
        weight *= w;
        for (int j = 0; j < D; ++j) weight_slope[j] *= j == k ? (high ? 1.0f : -1.0f) : w;
      }
      const float v = values[static_cast<std::size_t>(index(node))];
      value += weight * v;
      slope += weight_slope * v;
    }
    const Vec<D> outside = p - q;
    const float gap = outside.norm();
    if (gradient) *gradient = gap > 0.0f ? Vec<D>(outside / gap) : Vec<D>(slope / cell_size);
    return value + gap;
  }
};

/// Exact signed Euclidean distances of the nodes of an occupancy mask (negative inside):
/// the distance between node centres to the nearest node of the other kind, less half a
/// cell, so the surface lies half-way between a solid node and an empty one. Clamped to
/// +-band, then smoothed. Separable lower-envelope transform (Felzenszwalb and Huttenlocher
/// 2012), O(nodes).
template <int D>
void signed_distance_from_mask(SampledField<D>& field);

/// Re-computes the distances after field.solid changed inside the node box [lo, hi): only the
/// nodes within `band` (plus the smoothing's reach) of it, from the mask within twice that;
/// the whole field when the band is infinite.
template <int D>
void update_signed_distance(SampledField<D>& field, const std::array<std::int64_t, D>& lo,
                            const std::array<std::int64_t, D>& hi);

/// Exact signed distances of the nodes to a 2D polygon given as closed rings of vertices
/// (x, y pairs; `ring_sizes` vertices each): inside by the even-odd rule, so a ring inside
/// another is a hole.
void signed_distance_from_polygon(SampledField<2>& field, const std::vector<float>& xy,
                                  const std::vector<std::int64_t>& ring_sizes);

/// Signed distances of the nodes to a closed 3D triangle mesh (`xyz` vertex coordinates,
/// `triangles` three vertex indices each): exact point-triangle distances within `band` of the
/// surface (clamped to +-band beyond), the sign from the parity of the surface crossings along
/// each grid line. Throws std::invalid_argument for indices out of range, non-finite
/// vertices, or a mesh that is not closed (every edge must belong to exactly two triangles).
void signed_distance_from_mesh(SampledField<3>& field, const std::vector<float>& xyz,
                               const std::vector<std::int64_t>& triangles);

}  // namespace verletpp
