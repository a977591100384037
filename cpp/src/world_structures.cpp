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

constexpr float kPi = 3.14159265358979323846f;

// The current angle at b, as AngleConstraints measures it (2D signed, 3D unsigned).
template <int D> float current_angle(const Particles<D>& p, std::size_t a, std::size_t b, std::size_t c) {
  const Vec<D> u = row<D>(p.position.data(), a) - row<D>(p.position.data(), b);
  const Vec<D> v = row<D>(p.position.data(), c) - row<D>(p.position.data(), b);
  if constexpr (D == 2) {
    const float angle = std::atan2(u.x() * v.y() - u.y() * v.x(), u.dot(v));
    return angle <= -kPi ? kPi : angle;  // (-pi, pi]: straight is +pi whichever side of zero
  } else {
    return std::atan2(u.cross(v).norm(), u.dot(v));
  }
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

}  // namespace

template <int D>
std::int64_t World<D>::add_angle_constraints(std::size_t count, const std::int64_t* a, const std::int64_t* b,
                                             const std::int64_t* c, const float* min_angles, const float* max_angles,
                                             const float* compliances) {
  require((min_angles == nullptr) == (max_angles == nullptr), "min_angle and max_angle must be given together");
  std::vector<std::int32_t> ra(count), rb(count), rc(count);
  for (std::size_t k = 0; k < count; ++k) {
    ra[k] = static_cast<std::int32_t>(particle_row(a[k], element("a", k).c_str()));
    rb[k] = static_cast<std::int32_t>(particle_row(b[k], element("b", k).c_str()));
    rc[k] = static_cast<std::int32_t>(particle_row(c[k], element("c", k).c_str()));
    require(ra[k] != rb[k] && rb[k] != rc[k] && ra[k] != rc[k],
            "angle constraint " + std::to_string(k) + " must join three different particles");
    require_finite_at_least(compliances[k], 0.0f, element("compliance", k));
    if (!min_angles) continue;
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
  for (std::size_t k = 0; k < total; ++k) rows[k] = static_cast<std::int32_t>(particle_row(ids[k], element("ids", k).c_str()));
  if (rest_offsets)
    for (std::size_t k = 0; k < total * D; ++k) require_finite(rest_offsets[k], element("rest_offsets", k / D));
  constexpr int width = ShapeGroups<D>::rotation_width;
  if (rotations)
    for (std::size_t k = 0; k < group_count * width; ++k) require_finite(rotations[k], element("rotations", k / width));
  for (std::size_t g = 0, at = 0; g < group_count; at += static_cast<std::size_t>(sizes[g]), ++g) {
    std::vector<std::int32_t> sorted(rows.begin() + at, rows.begin() + at + sizes[g]);
    std::sort(sorted.begin(), sorted.end());
    require(std::adjacent_find(sorted.begin(), sorted.end()) == sorted.end(),
            "shape group " + std::to_string(g) + " lists a particle twice");
    bool dynamic = false;
    for (std::int32_t r : sorted) dynamic = dynamic || particles_.inverse_mass[r] > 0.0f;
    require(dynamic, "shape group " + std::to_string(g) + " has no dynamic particle");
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
  return s.ids.append(group_count);
}

template <int D>
std::int64_t World<D>::add_volume_constraint(std::size_t face_count, const std::int64_t* faces, float pressure,
                                             float compliance, const float* rest_volume) {
  require(face_count >= (D == 2 ? 3u : 4u), std::string("a closed boundary needs at least ") + (D == 2 ? "3 edges" : "4 triangles") +
                                                ", got " + std::to_string(face_count) + " faces");
  require_positive(pressure, "pressure");
  require_finite_at_least(compliance, 0.0f, "compliance");
  std::vector<std::int32_t> members, local(face_count * D);
  std::unordered_map<std::int32_t, std::int32_t> index_of;
  for (std::size_t k = 0; k < face_count * D; ++k) {
    const std::int32_t r = static_cast<std::int32_t>(particle_row(faces[k], element("faces", k / D).c_str()));
    auto [it, added] = index_of.emplace(r, static_cast<std::int32_t>(members.size()));
    if (added) members.push_back(r);
    local[k] = it->second;
  }
  for (std::size_t f = 0; f < face_count; ++f)
    for (int i = 0; i < D; ++i)
      for (int j = i + 1; j < D; ++j)
        require(local[f * D + i] != local[f * D + j], element("faces", f) + " repeats a particle");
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
  remove_constraint_rows(keep);

  AngleConstraints& angles = constraints_.angles;
  keep.assign(angles.size(), true);
  for (std::size_t k = 0; k < angles.size(); ++k)
    keep[k] = remap_rows(&angles.a[k], 1, remap) & remap_rows(&angles.b[k], 1, remap) & remap_rows(&angles.c[k], 1, remap);
  const std::vector<std::int64_t> angle_remap = angles.ids.compact(keep);
  for (auto* v : {&angles.a, &angles.b, &angles.c}) compact_rows(*v, angle_remap);
  for (auto* v : {&angles.min_angle, &angles.max_angle, &angles.compliance, &angles.lambda}) compact_rows(*v, angle_remap);
  angles.solve_order.dirty = true;

  ShapeGroups<D>& shapes = constraints_.shapes;
  keep.assign(shapes.size(), true);
  for (std::size_t g = 0; g < shapes.size(); ++g)
    keep[g] = remap_rows(shapes.members.data() + shapes.member_begin[g], shapes.member_begin[g + 1] - shapes.member_begin[g], remap);
  shapes.ids.compact(keep);
  const RangeCompactor groups{shapes.member_begin, keep};
  groups.items(shapes.members, 1);
  groups.items(shapes.rest_offset, D);
  groups.offsets();
  const std::vector<std::int64_t> group_remap = [&] {
    std::vector<std::int64_t> r(keep.size());
    for (std::size_t g = 0; g < keep.size(); ++g) r[g] = keep[g] ? 0 : -1;
    return r;
  }();
  compact_rows(shapes.stiffness, group_remap);
  compact_rows(shapes.rotation, group_remap, ShapeGroups<D>::rotation_width);
  compact_rows(shapes.center, group_remap, D);

  VolumeConstraints& volumes = constraints_.volumes;
  keep.assign(volumes.size(), true);
  for (std::size_t k = 0; k < volumes.size(); ++k)
    keep[k] = remap_rows(volumes.members.data() + volumes.member_begin[k], volumes.member_begin[k + 1] - volumes.member_begin[k], remap);
  const std::vector<std::int64_t> volume_remap = volumes.ids.compact(keep);
  RangeCompactor{volumes.member_begin, keep}.items(volumes.members, 1);
  RangeCompactor{volumes.face_begin, keep}.items(volumes.faces, D);
  RangeCompactor{volumes.member_begin, keep}.offsets();
  RangeCompactor{volumes.face_begin, keep}.offsets();
  for (auto* v : {&volumes.rest_volume, &volumes.pressure, &volumes.compliance, &volumes.lambda}) compact_rows(*v, volume_remap);

  Pins<D>& pins = constraints_.pins;
  keep.assign(pins.size(), true);
  for (std::size_t k = 0; k < pins.size(); ++k) keep[k] = remap_rows(&pins.particle[k], 1, remap);
  remove_pin_rows(keep);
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
  template void World<D>::remap_constraints(const std::vector<std::int64_t>&);
VERLETPP_INSTANTIATE(2)
VERLETPP_INSTANTIATE(3)
#undef VERLETPP_INSTANTIATE

}  // namespace verletpp
