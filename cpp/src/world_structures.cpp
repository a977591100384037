// Adding angle constraints, shape groups and volume constraints, and keeping every
// constraint type attached to its particles when particles are removed.
#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <unordered_map>

#include "constraint_passes.h"
#include "stages.h"
#include "validate.h"
#include "verletpp/world.h"

namespace verletpp {
namespace {

// The current angle at b.
template <int D> float current_angle(const Particles<D>& p, std::size_t a, std::size_t b, std::size_t c) {
  return angle_between<D>(Vec<D>(row<D>(p.position.data(), a) - row<D>(p.position.data(), b)),
                          Vec<D>(row<D>(p.position.data(), c) - row<D>(p.position.data(), b)));
}

// True when every arm a - b, c - b has a length (an angle to hold needs two directions).
template <int D> bool has_arms(const Particles<D>& p, std::size_t a, std::size_t b, std::size_t c) {
  const Vec<D> xb = row<D>(p.position.data(), b);
  return (row<D>(p.position.data(), a) - xb).squaredNorm() > 0.0f && (row<D>(p.position.data(), c) - xb).squaredNorm() > 0.0f;
}

// Keeps the ranges (groups) with keep[g]: `begin` has one entry per range plus one, and
// each per-item array holds its width of values per item of a range.
struct RangeCompactor {
  std::vector<std::int32_t>& begin;
  const std::vector<bool>& keep;
  template <typename T> void items(std::vector<T>& values, std::size_t width) const {
    std::size_t next = 0;
    for (std::size_t g = 0; g + 1 < begin.size(); ++g) {
      if (!keep[g]) continue;
      for (std::size_t k = begin[g] * width; k < begin[g + 1] * width; ++k) values[next++] = values[k];
    }
    values.resize(next);
  }
  void offsets() const {
    std::vector<std::int32_t> out{0};
    for (std::size_t g = 0; g + 1 < begin.size(); ++g)
      if (keep[g]) out.push_back(out.back() + begin[g + 1] - begin[g]);
    begin = out;
  }
};

// Maps particle rows through `remap` in place; returns whether every one survived.
bool remap_rows(std::int32_t* rows, std::size_t count, const std::vector<std::int64_t>& remap) {
  bool all = true;
  for (std::size_t k = 0; k < count; ++k) {
    const std::int64_t row = remap[rows[k]];
    all = all && row >= 0;
    rows[k] = static_cast<std::int32_t>(row);
  }
  return all;
}

// A closed oriented boundary: in 2D every member ends as many edges as it starts; in 3D
// every directed edge i->j of a triangle meets its reverse j->i exactly once. Only then do
// the volume gradients sum to zero (the constraint cannot push the body along).
template <int D> bool is_closed(const std::vector<std::int32_t>& faces, std::size_t face_count, std::size_t members) {
  if constexpr (D == 2) {
    std::vector<int> balance(members, 0);
    for (std::size_t f = 0; f < face_count; ++f) ++balance[faces[2 * f]], --balance[faces[2 * f + 1]];
    return std::all_of(balance.begin(), balance.end(), [](int b) { return b == 0; });
  } else {
    std::vector<std::uint64_t> edges;
    auto key = [](std::int32_t i, std::int32_t j) { return (std::uint64_t(std::uint32_t(i)) << 32) | std::uint32_t(j); };
    for (std::size_t f = 0; f < face_count; ++f)
      for (int e = 0; e < 3; ++e) edges.push_back(key(faces[3 * f + e], faces[3 * f + (e + 1) % 3]));
    std::sort(edges.begin(), edges.end());
    if (std::adjacent_find(edges.begin(), edges.end()) != edges.end()) return false;
    return std::all_of(edges.begin(), edges.end(), [&](std::uint64_t k) {
      return std::binary_search(edges.begin(), edges.end(), (k << 32) | (k >> 32));
    });
  }
}

}  // namespace

template <int D>
std::int64_t World<D>::add_angle_constraints(std::size_t count, const std::int64_t* a, const std::int64_t* b,
                                             const std::int64_t* c, const float* min_angles, const float* max_angles,
                                             const float* compliances) {
  require((min_angles == nullptr) == (max_angles == nullptr), "min_angle and max_angle must be given together");
  std::vector<std::int32_t> ra(count), rb(count), rc(count);
  for (std::size_t k = 0; k < count; ++k) {
    ra[k] = static_cast<std::int32_t>(particle_row(a[k], "a", k));
    rb[k] = static_cast<std::int32_t>(particle_row(b[k], "b", k));
    rc[k] = static_cast<std::int32_t>(particle_row(c[k], "c", k));
    require(ra[k] != rb[k] && rb[k] != rc[k] && ra[k] != rc[k],
            "angle constraint " + std::to_string(k) + " must join three different particles");
    require_compliance(compliances[k], element("compliance", k));
    if (!min_angles) {
      require(has_arms<D>(particles_, ra[k], rb[k], rc[k]),
              "angle constraint " + std::to_string(k) + " has a zero-length arm: no current angle to hold");
      continue;
    }
    require_finite(min_angles[k], element("min_angle", k));
    require_finite(max_angles[k], element("max_angle", k));
    const float span = max_angles[k] - min_angles[k];
    if (D == 2) {
      require(span >= 0.0f && span <= 2.0f * kPi, element("max_angle", k) + " must lie within 2 pi above min_angle, got " +
                                                      number(min_angles[k]) + ".." + number(max_angles[k]));
    } else {
      require(min_angles[k] >= 0.0f && span >= 0.0f && max_angles[k] <= kPi,
              element("min_angle", k) + ".." + element("max_angle", k) + " must satisfy 0 <= min <= max <= pi in 3D, got " +
                  number(min_angles[k]) + ".." + number(max_angles[k]));
    }
  }
  AngleConstraints& s = constraints_.angles;
  for (std::size_t k = 0; k < count; ++k) {
    s.a.push_back(ra[k]);
    s.b.push_back(rb[k]);
    s.c.push_back(rc[k]);
    const float now = min_angles ? 0.0f : current_angle<D>(particles_, ra[k], rb[k], rc[k]);
    s.min_angle.push_back(min_angles ? min_angles[k] : now);
    s.max_angle.push_back(max_angles ? max_angles[k] : now);
    s.compliance.push_back(compliances[k]);
  }
  s.lambda.resize(s.size(), 0.0f);
  s.solve_order.dirty = true;
  wake_all();  // an edit may move what sleeps
  return s.ids.append(count);
}

template <int D>
std::int64_t World<D>::add_shape_groups(std::size_t group_count, const std::int64_t* sizes, const std::int64_t* ids,
                                        const float* stiffnesses, const float* rest_offsets,
                                        const float* rotations) {
  std::size_t total = 0;
  for (std::size_t g = 0; g < group_count; ++g) {
    require(sizes[g] >= 1, element("sizes", g) + " must be >= 1, got " + std::to_string(sizes[g]));
    require(std::isfinite(stiffnesses[g]) && stiffnesses[g] >= 0.0f && stiffnesses[g] <= 1.0f,
            element("stiffness", g) + " must be in [0, 1], got " + number(stiffnesses[g]));
    total += static_cast<std::size_t>(sizes[g]);
  }
  std::vector<std::int32_t> rows(total);
  for (std::size_t k = 0; k < total; ++k) rows[k] = static_cast<std::int32_t>(particle_row(ids[k], "ids", k));
  constexpr int width = ShapeGroups<D>::rotation_width;
  require(!rotations || rest_offsets, "rotations restore saved groups and need their rest_offsets");
  for (std::size_t g = 0; rotations && g < group_count; ++g) {
    const Eigen::Map<const Eigen::Matrix<float, width, 1>> r(rotations + g * width);
    require(r.allFinite() && (D == 2 || std::abs(r.norm() - 1.0f) < 1e-3f),
            element("rotations", g) + (D == 2 ? " must be a finite angle" : " must be a unit quaternion (x, y, z, w)"));
  }
  for (std::size_t g = 0, at = 0; g < group_count; at += static_cast<std::size_t>(sizes[g]), ++g) {
    std::vector<std::int32_t> sorted(rows.begin() + at, rows.begin() + at + sizes[g]);
    std::sort(sorted.begin(), sorted.end());
    require(std::adjacent_find(sorted.begin(), sorted.end()) == sorted.end(),
            "shape group " + std::to_string(g) + " lists a particle twice");
    bool dynamic = false;
    for (std::int32_t r : sorted) dynamic = dynamic || particles_.inverse_mass[r] > 0.0f;
    require(dynamic, "shape group " + std::to_string(g) + " has no dynamic particle");
    if (!rest_offsets) continue;
    // Offsets say where each member sits relative to the centre of mass: they must average to it.
    float total = 0.0f, extent = 0.0f;
    Vec<D> mean = Vec<D>::Zero();
    for (std::size_t m = at; m < at + static_cast<std::size_t>(sizes[g]); ++m) {
      const Vec<D> q = row<D>(rest_offsets, m);
      if (!q.allFinite()) throw std::invalid_argument(element("rest_offsets", m) + " must be finite");
      extent = std::max(extent, q.norm());
      const float w = particles_.inverse_mass[rows[m]];
      if (w > 0.0f) total += 1.0f / w, mean += q / w;
    }
    require((mean / total).norm() <= 1e-4f * extent + 1e-7f,
            "rest_offsets of shape group " + std::to_string(g) + " must be centred on its centre of mass (mass-weighted mean " +
                number((mean / total).norm()) + " from it)");
  }
  ShapeGroups<D>& s = constraints_.shapes;
  for (std::size_t g = 0, at = 0; g < group_count; at += static_cast<std::size_t>(sizes[g]), ++g) {
    const std::size_t first = s.members.size();
    s.members.insert(s.members.end(), rows.begin() + at, rows.begin() + at + sizes[g]);
    s.member_begin.push_back(static_cast<std::int32_t>(s.members.size()));
    s.stiffness.push_back(stiffnesses[g]);
    s.rotation.resize(s.rotation.size() + width, 0.0f);
    if (D == 3) s.rotation.back() = 1.0f;  // identity quaternion (x, y, z, w)
    s.center.resize(s.center.size() + D, 0.0f);
    s.rest_offset.resize(s.members.size() * D, 0.0f);
    if (rest_offsets) {
      std::copy(rest_offsets + at * D, rest_offsets + (at + sizes[g]) * D, s.rest_offset.begin() + first * D);
      fit_shape_group<D>(particles_, s, s.size() - 1);
      // A saved rotation is the warm start the group had: keep it, so a restored world
      // continues bit for bit.
      if (rotations) std::copy(rotations + g * width, rotations + (g + 1) * width, s.rotation.end() - width);
      continue;
    }
    // Rest offsets: the current positions about their centre of mass (the fit's weights).
    fit_shape_group<D>(particles_, s, s.size() - 1);
    const Vec<D> center = row<D>(s.center.data(), s.size() - 1);
    for (std::size_t m = first; m < s.members.size(); ++m)
      row<D>(s.rest_offset.data(), m) = row<D>(particles_.position.data(), s.members[m]) - center;
  }
  wake_all();  // an edit may move what sleeps
  return s.ids.append(group_count);
}

template <int D>
std::int64_t World<D>::add_volume_constraint(std::size_t face_count, const std::int64_t* faces, float pressure,
                                             float compliance, const float* rest_volume) {
  require(face_count >= (D == 2 ? 3u : 4u), std::string("a closed boundary needs at least ") + (D == 2 ? "3 edges" : "4 triangles") +
                                                ", got " + std::to_string(face_count) + " faces");
  require_positive(pressure, "pressure");
  require_compliance(compliance, "compliance");
  std::vector<std::int32_t> members, local(face_count * D);
  std::unordered_map<std::int32_t, std::int32_t> index_of;
  for (std::size_t k = 0; k < face_count * D; ++k) {
    const std::int32_t r = static_cast<std::int32_t>(particle_row(faces[k], "faces", k / D));
    auto [it, added] = index_of.emplace(r, static_cast<std::int32_t>(members.size()));
    if (added) members.push_back(r);
    local[k] = it->second;
  }
  for (std::size_t f = 0; f < face_count; ++f)
    for (int i = 0; i < D; ++i)
      for (int j = i + 1; j < D; ++j)
        if (local[f * D + i] == local[f * D + j]) throw std::invalid_argument(element("faces", f) + " repeats a particle");
  require(is_closed<D>(local, face_count, members.size()),
          std::string("faces must form a closed, consistently oriented boundary (") +
              (D == 2 ? "every particle starts one edge and ends one" : "every edge i->j has exactly one j->i") +
              "): an open one would push the body along");
  // Measure the rest volume on a one-row store first, so a degenerate input changes nothing.
  VolumeConstraints one;
  one.members = members;
  one.member_begin = {0, static_cast<std::int32_t>(members.size())};
  one.faces = local;
  one.face_begin = {0, static_cast<std::int32_t>(face_count)};
  const float rest = rest_volume ? *rest_volume : enclosed_volume<D>(particles_, one, 0);
  require(std::isfinite(rest) && std::abs(rest) > 0.0f, rest_volume ? "rest_volume must be finite and non-zero"
                                                                    : "faces enclose no area or volume");
  VolumeConstraints& s = constraints_.volumes;
  s.members.insert(s.members.end(), members.begin(), members.end());
  s.member_begin.push_back(static_cast<std::int32_t>(s.members.size()));
  s.faces.insert(s.faces.end(), local.begin(), local.end());
  s.face_begin.push_back(static_cast<std::int32_t>(s.faces.size() / D));
  s.rest_volume.push_back(rest);
  s.pressure.push_back(pressure);
  s.compliance.push_back(compliance);
  s.lambda.push_back(0.0f);
  wake_all();  // an edit may move what sleeps
  return s.ids.append(1);
}

template <int D> std::vector<float> World<D>::enclosed_volumes() const {
  std::vector<float> out(constraints_.volumes.size());
  for (std::size_t k = 0; k < out.size(); ++k) out[k] = enclosed_volume<D>(particles_, constraints_.volumes, k);
  return out;
}

// Constraints follow their particles; those that lost any particle go with them.
template <int D> void World<D>::remap_constraints(const std::vector<std::int64_t>& remap) {
  DistanceConstraints& distance = constraints_.distance;
  std::vector<bool> keep(distance.size());
  for (std::size_t k = 0; k < distance.size(); ++k)
    keep[k] = remap_rows(&distance.a[k], 1, remap) & remap_rows(&distance.b[k], 1, remap);
  remove_distance_rows(keep);

  AngleConstraints& angles = constraints_.angles;
  keep.assign(angles.size(), true);
  for (std::size_t k = 0; k < angles.size(); ++k)
    keep[k] = remap_rows(&angles.a[k], 1, remap) & remap_rows(&angles.b[k], 1, remap) & remap_rows(&angles.c[k], 1, remap);
  remove_angle_rows(keep);

  // A shape group loses only the removed members (a rigid body is chipped, not destroyed)
  // and its rest offsets are re-centred on what remains; with no dynamic member left it goes.
  ShapeGroups<D>& shapes = constraints_.shapes;
  std::vector<std::int64_t> member_keep(shapes.members.size());
  std::vector<bool> lost(shapes.size(), false);
  keep.assign(shapes.size(), false);
  for (std::size_t g = 0; g < shapes.size(); ++g) {
    for (std::int32_t m = shapes.member_begin[g]; m < shapes.member_begin[g + 1]; ++m) {
      const std::int64_t row = remap[shapes.members[m]];
      shapes.members[m] = static_cast<std::int32_t>(row);
      member_keep[m] = row;
      lost[g] = lost[g] || row < 0;
      keep[g] = keep[g] || (row >= 0 && particles_.inverse_mass[row] > 0.0f);
    }
  }
  remove_shape_rows(keep, member_keep);
  for (std::size_t g = 0, kept = 0; g < lost.size(); ++g) {
    if (!keep[g]) continue;
    if (lost[g]) recentre_rest_offsets<D>(particles_, shapes, kept);  // kept = its row now
    ++kept;
  }

  VolumeConstraints& volumes = constraints_.volumes;
  keep.assign(volumes.size(), true);
  for (std::size_t k = 0; k < volumes.size(); ++k)
    keep[k] = remap_rows(volumes.members.data() + volumes.member_begin[k], volumes.member_begin[k + 1] - volumes.member_begin[k], remap);
  remove_volume_rows(keep);

  Pins<D>& pins = constraints_.pins;
  keep.assign(pins.size(), true);
  for (std::size_t k = 0; k < pins.size(); ++k) keep[k] = remap_rows(&pins.particle[k], 1, remap);
  remove_pin_rows(keep);
}

template <int D> void World<D>::remove_angle_rows(const std::vector<bool>& keep) {
  AngleConstraints& angles = constraints_.angles;
  const std::vector<std::int64_t> remap = angles.ids.compact(keep);
  for (auto* v : {&angles.a, &angles.b, &angles.c}) compact_rows(*v, remap);
  for (auto* v : {&angles.min_angle, &angles.max_angle, &angles.compliance, &angles.lambda}) compact_rows(*v, remap);
  angles.solve_order.dirty = true;
}

// Keeps the groups with keep[g] and, inside them, the members with member_keep[m] >= 0.
template <int D>
void World<D>::remove_shape_rows(const std::vector<bool>& keep, std::vector<std::int64_t> member_keep) {
  ShapeGroups<D>& shapes = constraints_.shapes;
  std::vector<std::int32_t> begin{0};
  for (std::size_t g = 0; g < shapes.size(); ++g) {
    std::int32_t count = 0;
    for (std::int32_t m = shapes.member_begin[g]; m < shapes.member_begin[g + 1]; ++m) {
      if (!keep[g]) member_keep[m] = -1;
      count += member_keep[m] >= 0;
    }
    if (keep[g]) begin.push_back(begin.back() + count);
  }
  const std::vector<std::int64_t> group_remap = shapes.ids.compact(keep);
  compact_rows(shapes.members, member_keep);
  compact_rows(shapes.rest_offset, member_keep, D);
  compact_rows(shapes.stiffness, group_remap);
  compact_rows(shapes.rotation, group_remap, ShapeGroups<D>::rotation_width);
  compact_rows(shapes.center, group_remap, D);
  shapes.member_begin = begin;
}

template <int D> void World<D>::remove_volume_rows(const std::vector<bool>& keep) {
  VolumeConstraints& volumes = constraints_.volumes;
  const std::vector<std::int64_t> remap = volumes.ids.compact(keep);
  const RangeCompactor by_members{volumes.member_begin, keep}, by_faces{volumes.face_begin, keep};
  by_members.items(volumes.members, 1);
  by_faces.items(volumes.faces, D);
  by_members.offsets();
  by_faces.offsets();
  for (auto* v : {&volumes.rest_volume, &volumes.pressure, &volumes.compliance, &volumes.lambda}) compact_rows(*v, remap);
}

template <int D> void World<D>::remove_distance_constraints(const std::int64_t* ids, std::size_t count) {
  remove_distance_rows(keep_all_but(constraints_.distance.ids, ids, count, "ids", "distance constraint"));
  wake_all();  // an edit may move what sleeps
}
template <int D> void World<D>::remove_angle_constraints(const std::int64_t* ids, std::size_t count) {
  remove_angle_rows(keep_all_but(constraints_.angles.ids, ids, count, "ids", "angle constraint"));
  wake_all();  // an edit may move what sleeps
}
template <int D> void World<D>::remove_shape_groups(const std::int64_t* ids, std::size_t count) {
  remove_shape_rows(keep_all_but(constraints_.shapes.ids, ids, count, "ids", "shape group"),
                    std::vector<std::int64_t>(constraints_.shapes.members.size(), 0));
  forget_frame_start();
  wake_all();  // an edit may move what sleeps
}
template <int D> void World<D>::remove_volume_constraints(const std::int64_t* ids, std::size_t count) {
  remove_volume_rows(keep_all_but(constraints_.volumes.ids, ids, count, "ids", "volume constraint"));
  wake_all();  // an edit may move what sleeps
}

#define VERLETPP_INSTANTIATE(D)                                                                                     \
  template std::int64_t World<D>::add_angle_constraints(std::size_t, const std::int64_t*, const std::int64_t*,      \
                                                        const std::int64_t*, const float*, const float*,            \
                                                        const float*);                                              \
  template std::int64_t World<D>::add_shape_groups(std::size_t, const std::int64_t*, const std::int64_t*,           \
                                                   const float*, const float*, const float*);                       \
  template std::int64_t World<D>::add_volume_constraint(std::size_t, const std::int64_t*, float, float,             \
                                                        const float*);                                              \
  template std::vector<float> World<D>::enclosed_volumes() const;                                                   \
  template void World<D>::remap_constraints(const std::vector<std::int64_t>&);                                      \
  template void World<D>::remove_angle_rows(const std::vector<bool>&);                                              \
  template void World<D>::remove_shape_rows(const std::vector<bool>&, std::vector<std::int64_t>);                  \
  template void World<D>::remove_volume_rows(const std::vector<bool>&);                                             \
  template void World<D>::remove_distance_constraints(const std::int64_t*, std::size_t);                           \
  template void World<D>::remove_angle_constraints(const std::int64_t*, std::size_t);                              \
  template void World<D>::remove_shape_groups(const std::int64_t*, std::size_t);                                   \
  template void World<D>::remove_volume_constraints(const std::int64_t*, std::size_t);
VERLETPP_INSTANTIATE(2)
VERLETPP_INSTANTIATE(3)
#undef VERLETPP_INSTANTIATE

}  // namespace verletpp
