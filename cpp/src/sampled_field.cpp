// Building sampled distance fields: from an occupancy mask (exact Euclidean distance
// transform), from a 2D polygon (exact point-segment distances), and re-computing an edited
// region of a mask.
#include "verletpp/sampled_field.h"

#include <cmath>
#include <limits>
#include <stdexcept>

#include "validate.h"

namespace verletpp {
namespace {

/// A squared distance past any the clamped result can use (finite, so the envelope's
/// intersections stay ordinary numbers).
constexpr double kFar = 1e20;

/// The squared distance transform of one line in place: out[i] = min_j f[j] + (i - j)^2,
/// by the lower envelope of the parabolas rooted at each j.
void transform_line(double* f, std::int64_t n, std::int64_t stride, std::vector<double>& line,
                    std::vector<std::int64_t>& root, std::vector<double>& boundary) {
  line.resize(n);
  root.resize(n);
  boundary.resize(n + 1);
  for (std::int64_t i = 0; i < n; ++i) line[i] = f[i * stride];
  std::int64_t k = 0;
  root[0] = 0;
  const double infinity = std::numeric_limits<double>::infinity();
  boundary[0] = -infinity;
  boundary[1] = infinity;
  for (std::int64_t q = 1; q < n; ++q) {
    double s;
    for (;;) {  // drop the parabolas q's hides; boundary[0] = -inf stops it at the first
      const std::int64_t v = root[k];
      s = ((line[q] + double(q) * q) - (line[v] + double(v) * v)) / (2.0 * double(q - v));
      if (s > boundary[k]) break;
      --k;
    }
    ++k;
    root[k] = q;
    boundary[k] = s;
    boundary[k + 1] = infinity;
  }
  k = 0;
  for (std::int64_t i = 0; i < n; ++i) {
    while (boundary[k + 1] < double(i)) ++k;
    const double d = double(i - root[k]);
    f[i * stride] = std::min(kFar, line[root[k]] + d * d);
  }
}

/// Squared distances (in nodes) from every node to the nearest node where `feature` holds.
template <int D>
std::vector<double> squared_distances(const std::array<std::int64_t, D>& dims, const std::vector<std::uint8_t>& solid,
                                      std::uint8_t feature) {
  std::vector<double> f(solid.size());
  for (std::size_t i = 0; i < solid.size(); ++i) f[i] = solid[i] == feature ? 0.0 : kFar;
  std::vector<double> line, boundary;
  std::vector<std::int64_t> root;
  std::int64_t stride = 1;
  for (int axis = D - 1; axis >= 0; --axis) {
    const std::int64_t n = dims[axis], block = stride * n;
    // Every line along `axis`: starts at (outer * block + inner), inner < stride.
    for (std::int64_t outer = 0; outer < static_cast<std::int64_t>(f.size()) / block; ++outer)
      for (std::int64_t inner = 0; inner < stride; ++inner)
        transform_line(f.data() + outer * block + inner, n, stride, line, root, boundary);
    stride = block;
  }
  return f;
}

/// One [1 2 1] / 4 pass along every axis, the border node repeated.
template <int D> void smooth(SampledField<D>& field) {
  std::vector<float> line;
  std::int64_t stride = 1;
  for (int axis = D - 1; axis >= 0; --axis) {
    const std::int64_t n = field.dims[axis], block = stride * n;
    line.resize(n);
    for (std::int64_t outer = 0; outer < field.node_count() / block; ++outer)
      for (std::int64_t inner = 0; inner < stride; ++inner) {
        float* f = field.values.data() + outer * block + inner;
        for (std::int64_t i = 0; i < n; ++i) line[i] = f[i * stride];
        for (std::int64_t i = 0; i < n; ++i)
          f[i * stride] = 0.25f * line[std::max<std::int64_t>(i - 1, 0)] + 0.5f * line[i] +
                          0.25f * line[std::min(i + 1, n - 1)];
      }
    stride = block;
  }
}

template <int D> void require_grid(const SampledField<D>& field) {
  for (int k = 0; k < D; ++k)
    if (field.dims[k] < 2) throw std::invalid_argument("a sampled field needs at least 2 nodes along every axis");
  if (!(field.cell_size > 0.0f) || !std::isfinite(field.cell_size))
    throw std::invalid_argument("cell_size must be finite and > 0");
  if (!(field.band > 0.0f)) throw std::invalid_argument("band must be > 0");
  if (field.smoothing < 0 || field.smoothing > 16) throw std::invalid_argument("smoothing must be in [0, 16] passes");
}

template <int D> void require_mask(const SampledField<D>& field) {
  require_grid<D>(field);
  if (static_cast<std::int64_t>(field.solid.size()) != field.node_count())
    throw std::invalid_argument("the occupancy mask must have one entry per node");
}

}  // namespace

template <int D> void signed_distance_from_mask(SampledField<D>& field) {
  require_mask<D>(field);
  const std::vector<double> to_solid = squared_distances<D>(field.dims, field.solid, 1);
  const std::vector<double> to_empty = squared_distances<D>(field.dims, field.solid, 0);
  field.values.resize(field.solid.size());
  const double h = field.cell_size, band = std::min<double>(field.band, kMaxCoordinate);
  for (std::size_t i = 0; i < field.solid.size(); ++i) {
    const double d = field.solid[i] ? -(std::sqrt(to_empty[i]) * h - 0.5 * h) : std::sqrt(to_solid[i]) * h - 0.5 * h;
    field.values[i] = static_cast<float>(std::clamp(d, -band, band));
  }
  for (std::int32_t pass = 0; pass < field.smoothing; ++pass) smooth<D>(field);
}

template <int D>
void update_signed_distance(SampledField<D>& field, const std::array<std::int64_t, D>& lo,
                            const std::array<std::int64_t, D>& hi) {
  if (!std::isfinite(field.band)) {  // every node may depend on the edit
    signed_distance_from_mask<D>(field);
    return;
  }
  // Nodes within `reach` of the box may change (the band, and as far again as the smoothing
  // spreads a change); they read the mask within 2 reach of it.
  const std::int64_t reach = static_cast<std::int64_t>(std::ceil(field.band / field.cell_size)) + 1 + field.smoothing;
  SampledField<D> window;
  window.cell_size = field.cell_size;
  window.band = field.band;
  window.smoothing = field.smoothing;
  std::array<std::int64_t, D> start{}, write_lo{}, write_hi{};
  for (int k = 0; k < D; ++k) {
    start[k] = std::max<std::int64_t>(0, lo[k] - 2 * reach);
    window.dims[k] = std::min(field.dims[k], hi[k] + 2 * reach) - start[k];
    window.dims[k] = std::max<std::int64_t>(window.dims[k], 2);
    start[k] = std::min(start[k], field.dims[k] - window.dims[k]);
    write_lo[k] = std::max<std::int64_t>(0, lo[k] - reach);
    write_hi[k] = std::min(field.dims[k], hi[k] + reach);
  }
  // Copies between the window and the field, node by node in the window.
  auto each_window_node = [&](auto&& visit) {
    std::array<std::int64_t, D> local{};
    for (std::int64_t i = 0, n = window.node_count(); i < n; ++i) {
      std::int64_t rest = i;
      for (int k = D - 1; k >= 0; --k) local[k] = rest % window.dims[k], rest /= window.dims[k];
      std::array<std::int64_t, D> node{};
      for (int k = 0; k < D; ++k) node[k] = start[k] + local[k];
      visit(i, node);
    }
  };
  window.solid.resize(static_cast<std::size_t>(window.node_count()));
  each_window_node([&](std::int64_t i, const std::array<std::int64_t, D>& node) {
    window.solid[i] = field.solid[field.index(node)];
  });
  signed_distance_from_mask<D>(window);
  each_window_node([&](std::int64_t i, const std::array<std::int64_t, D>& node) {
    for (int k = 0; k < D; ++k)
      if (node[k] < write_lo[k] || node[k] >= write_hi[k]) return;
    field.values[field.index(node)] = window.values[i];
  });
}

void signed_distance_from_polygon(SampledField<2>& field, const std::vector<float>& xy,
                                  const std::vector<std::int64_t>& ring_sizes) {
  require_grid<2>(field);
  std::int64_t total = 0;
  for (std::int64_t size : ring_sizes) {
    if (size < 3) throw std::invalid_argument("every polygon ring needs at least 3 vertices");
    total += size;
  }
  if (2 * total != static_cast<std::int64_t>(xy.size()))
    throw std::invalid_argument("the polygon's vertex count does not match its rings");
  for (float v : xy)
    if (!std::isfinite(v)) throw std::invalid_argument("polygon vertices must be finite");
  field.solid.clear();
  const double band = std::min<double>(field.band, kMaxCoordinate);
  field.values.resize(static_cast<std::size_t>(field.node_count()));
  for (std::int64_t i = 0; i < field.dims[0]; ++i)
    for (std::int64_t j = 0; j < field.dims[1]; ++j) {
      const double px = field.origin[0] + double(field.cell_size) * i, py = field.origin[1] + double(field.cell_size) * j;
      double nearest = kFar;
      bool inside = false;
      std::int64_t first = 0;
      for (std::int64_t size : ring_sizes) {
        for (std::int64_t e = 0; e < size; ++e) {
          const std::int64_t a = first + e, b = first + (e + 1) % size;
          const double ax = xy[2 * a], ay = xy[2 * a + 1], bx = xy[2 * b], by = xy[2 * b + 1];
          const double ex = bx - ax, ey = by - ay, length2 = ex * ex + ey * ey;
          const double t = length2 > 0.0 ? std::clamp(((px - ax) * ex + (py - ay) * ey) / length2, 0.0, 1.0) : 0.0;
          const double dx = px - ax - t * ex, dy = py - ay - t * ey;
          nearest = std::min(nearest, dx * dx + dy * dy);
          if ((ay > py) != (by > py) && px < ax + (py - ay) / (by - ay) * ex) inside = !inside;
        }
        first += size;
      }
      const double d = std::sqrt(nearest);
      field.values[static_cast<std::size_t>(field.index({i, j}))] =
          static_cast<float>(std::clamp(inside ? -d : d, -band, band));
    }
}

template void signed_distance_from_mask<2>(SampledField<2>&);
template void signed_distance_from_mask<3>(SampledField<3>&);
template void update_signed_distance<2>(SampledField<2>&, const std::array<std::int64_t, 2>&,
                                        const std::array<std::int64_t, 2>&);
template void update_signed_distance<3>(SampledField<3>&, const std::array<std::int64_t, 3>&,
                                        const std::array<std::int64_t, 3>&);

}  // namespace verletpp

namespace verletpp {
namespace {

using V3 = Eigen::Vector3d;

/// The point of triangle abc closest to p (Ericson, Real-Time Collision Detection, 5.1.5).
V3 closest_on_triangle(const V3& p, const V3& a, const V3& b, const V3& c) {
  const V3 ab = b - a, ac = c - a, ap = p - a;
  const double d1 = ab.dot(ap), d2 = ac.dot(ap);
  if (d1 <= 0 && d2 <= 0) return a;
  const V3 bp = p - b;
  const double d3 = ab.dot(bp), d4 = ac.dot(bp);
  if (d3 >= 0 && d4 <= d3) return b;
  const double vc = d1 * d4 - d3 * d2;
  if (vc <= 0 && d1 >= 0 && d3 <= 0) return a + d1 / (d1 - d3) * ab;
  const V3 cp = p - c;
  const double d5 = ab.dot(cp), d6 = ac.dot(cp);
  if (d6 >= 0 && d5 <= d6) return c;
  const double vb = d5 * d2 - d1 * d6;
  if (vb <= 0 && d2 >= 0 && d6 <= 0) return a + d2 / (d2 - d6) * ac;
  const double va = d3 * d6 - d5 * d4;
  if (va <= 0 && (d4 - d3) >= 0 && (d5 - d6) >= 0) return b + (d4 - d3) / ((d4 - d3) + (d5 - d6)) * (c - b);
  const double denominator = 1.0 / (va + vb + vc);
  return a + ab * (vb * denominator) + ac * (vc * denominator);
}

void require_closed(const std::vector<std::int64_t>& triangles) {
  std::vector<std::pair<std::int64_t, std::int64_t>> edges;
  edges.reserve(triangles.size());
  for (std::size_t t = 0; t < triangles.size(); t += 3)
    for (int e = 0; e < 3; ++e) {
      const std::int64_t u = triangles[t + e], v = triangles[t + (e + 1) % 3];
      edges.emplace_back(std::min(u, v), std::max(u, v));
    }
  std::sort(edges.begin(), edges.end());
  for (std::size_t k = 0; k < edges.size();) {
    std::size_t same = k;
    while (same < edges.size() && edges[same] == edges[k]) ++same;
    if (same - k != 2)
      throw std::invalid_argument("the mesh must be closed: edge (" + std::to_string(edges[k].first) + ", " +
                                  std::to_string(edges[k].second) + ") belongs to " + std::to_string(same - k) +
                                  " triangle(s), not 2");
    k = same;
  }
}

}  // namespace

void signed_distance_from_mesh(SampledField<3>& field, const std::vector<float>& xyz,
                               const std::vector<std::int64_t>& triangles) {
  require_grid<3>(field);
  if (xyz.size() % 3 != 0 || triangles.size() % 3 != 0 || triangles.empty())
    throw std::invalid_argument("a mesh needs vertices (x, y, z) and triangles of three vertex indices");
  const std::int64_t vertices = static_cast<std::int64_t>(xyz.size() / 3);
  for (float v : xyz)
    if (!std::isfinite(v)) throw std::invalid_argument("mesh vertices must be finite");
  for (std::int64_t i : triangles)
    if (i < 0 || i >= vertices) throw std::invalid_argument("triangles must index the vertices (0 .. " + std::to_string(vertices - 1) + "), got " + std::to_string(i));
  require_closed(triangles);
  const double h = field.cell_size;
  const double band = std::min<double>(field.band, kMaxCoordinate);
  auto vertex = [&](std::int64_t i) { return V3(xyz[3 * i], xyz[3 * i + 1], xyz[3 * i + 2]); };
  const V3 origin = field.origin.cast<double>();
  const std::array<std::int64_t, 3>& n = field.dims;
  // Unsigned distances, exact within the band: each triangle visits the nodes of its box
  // grown by the band (all nodes when the band is unbounded).
  std::vector<double> nearest(static_cast<std::size_t>(field.node_count()), band);
  for (std::size_t t = 0; t < triangles.size(); t += 3) {
    const V3 a = vertex(triangles[t]), b = vertex(triangles[t + 1]), c = vertex(triangles[t + 2]);
    const V3 lo = a.cwiseMin(b).cwiseMin(c).array() - band, hi = a.cwiseMax(b).cwiseMax(c).array() + band;
    std::array<std::int64_t, 3> first{}, last{};
    for (int k = 0; k < 3; ++k) {
      first[k] = std::clamp<std::int64_t>(static_cast<std::int64_t>(std::ceil((lo[k] - origin[k]) / h)), 0, n[k]);
      last[k] = std::clamp<std::int64_t>(static_cast<std::int64_t>(std::floor((hi[k] - origin[k]) / h)) + 1, 0, n[k]);
    }
    for (std::int64_t i = first[0]; i < last[0]; ++i)
      for (std::int64_t j = first[1]; j < last[1]; ++j)
        for (std::int64_t k = first[2]; k < last[2]; ++k) {
          const V3 p = origin + h * V3(double(i), double(j), double(k));
          double& best = nearest[static_cast<std::size_t>(field.index({i, j, k}))];
          best = std::min(best, (p - closest_on_triangle(p, a, b, c)).norm());
        }
  }
  // Inside or out, line by line along x: where the line crosses the surface, parity flips. The
  // lines are nudged off the grid by a small irrational fraction of a cell, so they miss the
  // mesh's edges and vertices (which a line through them would count twice).
  const double dy = 1e-4 * h * std::sqrt(2.0), dz = 1e-4 * h * std::sqrt(3.0);
  std::vector<std::uint8_t> inside(nearest.size(), 0);
  std::vector<double> crossings;
  for (std::int64_t j = 0; j < n[1]; ++j)
    for (std::int64_t k = 0; k < n[2]; ++k) {
      const double y = origin[1] + h * j + dy, z = origin[2] + h * k + dz;
      crossings.clear();
      for (std::size_t t = 0; t < triangles.size(); t += 3) {
        const V3 a = vertex(triangles[t]), b = vertex(triangles[t + 1]), c = vertex(triangles[t + 2]);
        // Barycentric coordinates of (y, z) in the triangle's projection on the yz plane.
        const double area = (b[1] - a[1]) * (c[2] - a[2]) - (c[1] - a[1]) * (b[2] - a[2]);
        if (area == 0.0) continue;
        const double u = ((b[1] - y) * (c[2] - z) - (c[1] - y) * (b[2] - z)) / area;
        const double v = ((c[1] - y) * (a[2] - z) - (a[1] - y) * (c[2] - z)) / area;
        const double w = 1.0 - u - v;
        if (u < 0 || v < 0 || w < 0) continue;
        crossings.push_back(u * a[0] + v * b[0] + w * c[0]);
      }
      std::sort(crossings.begin(), crossings.end());
      std::size_t passed = 0;
      for (std::int64_t i = 0; i < n[0]; ++i) {
        const double x = origin[0] + h * i;
        while (passed < crossings.size() && crossings[passed] < x) ++passed;
        inside[static_cast<std::size_t>(field.index({i, j, k}))] = passed % 2;
      }
    }
  field.solid.clear();
  field.values.resize(nearest.size());
  for (std::size_t i = 0; i < nearest.size(); ++i)
    field.values[i] = static_cast<float>(inside[i] ? -nearest[i] : nearest[i]);
}

}  // namespace verletpp
