// Shape groups: adding them (with their checks and their members' collision exclusions),
// removing them, following their particles, and shape matching in stage 3: each group is
// pulled toward its rest shape moved by the best-fit rigid motion of its current positions
// (Mueller et al. 2005).
#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <numeric>
#include <stdexcept>

#include "constraint_passes.h"
#include "snapshot_checks.h"
#include "validate.h"
#include "verletpp/world.h"

namespace verletpp {
namespace {

// The rotation R maximising sum m (x - c) . (R q), q the rest offsets, is the rotational
// part of A = sum m (x - c) q^T. In 2D it has a closed form: with R(theta), the sum is
// cos theta (A00 + A11) + sin theta (A10 - A01).
inline float best_rotation(const Mat<2>& a, float previous) {
  const float s = a(1, 0) - a(0, 1), c = a(0, 0) + a(1, 1);
  return s == 0.0f && c == 0.0f ? previous : std::atan2(s, c);
}

// In 3D: the iteration of Mueller et al. 2016 ("A robust method to extract the rotational
// part of deformations"), warm-started from the last fit. Each step turns R about
// omega = sum_i r_i x a_i / |sum_i r_i . a_i| (r_i, a_i the columns of R and A), which
// vanishes at the polar rotation. It has no degenerate cases: flat or collinear groups
// keep the rotation about their free axes that they had.
inline Eigen::Quaternionf best_rotation(const Mat<3>& a, Eigen::Quaternionf q) {
  const float scale = a.norm();
  if (!(scale > 0.0f)) return q;
  const Mat<3> an = a / scale;
  for (int iteration = 0; iteration < 16; ++iteration) {
    const Mat<3> r = q.toRotationMatrix();
    const Vec<3> omega = (r.col(0).cross(an.col(0)) + r.col(1).cross(an.col(1)) + r.col(2).cross(an.col(2))) /
                         (std::abs(r.col(0).dot(an.col(0)) + r.col(1).dot(an.col(1)) + r.col(2).dot(an.col(2))) + 1e-9f);
    const float turn = omega.norm();
    if (turn < 1e-7f) break;
    q = Eigen::Quaternionf(Eigen::AngleAxisf(turn, omega / turn)) * q;
    q.normalize();
  }
  return q;
}

template <int D> Mat<D> rotation_of(const ShapeGroups<D>& groups, std::size_t g) {
  const float* r = groups.rotation.data() + g * ShapeGroups<D>::rotation_width;
  if constexpr (D == 2) {
    Mat<2> m;
    m << std::cos(r[0]), -std::sin(r[0]), std::sin(r[0]), std::cos(r[0]);
    return m;
  } else {
    return Eigen::Quaternionf(r[3], r[0], r[1], r[2]).toRotationMatrix();
  }
}

}  // namespace

// Kinematic members (inverse mass 0) are not moved and do not weigh in the fit: the group
// is the rigid motion of its dynamic members. Positions enter relative to the first
// member, so far from the origin the sums keep their precision.
template <int D> Vec<D> fit_shape_group(const Particles<D>& p, ShapeGroups<D>& groups, std::size_t g) {
  const std::int32_t begin = groups.member_begin[g], end = groups.member_begin[g + 1];
  const Vec<D> origin = row<D>(p.position.data(), groups.members[begin]);
  float total = 0.0f;
  Vec<D> moment = Vec<D>::Zero();
  for (std::int32_t m = begin; m < end; ++m) {
    const std::size_t i = groups.members[m];
    const float w = p.inverse_mass[i];
    if (w <= 0.0f) continue;
    total += 1.0f / w;
    moment += (row<D>(p.position.data(), i) - origin) / w;
  }
  if (total <= 0.0f) return Vec<D>::Zero();
  const Vec<D> offset = moment / total;  // centre of mass minus origin
  Mat<D> a = Mat<D>::Zero();
  for (std::int32_t m = begin; m < end; ++m) {
    const std::size_t i = groups.members[m];
    const float w = p.inverse_mass[i];
    if (w <= 0.0f) continue;
    a += (row<D>(p.position.data(), i) - origin - offset) * row<D>(groups.rest_offset.data(), m).transpose() / w;
  }
  row<D>(groups.center.data(), g) = origin + offset;
  float* r = groups.rotation.data() + g * ShapeGroups<D>::rotation_width;
  if constexpr (D == 2) {
    r[0] = best_rotation(a, r[0]);
  } else {
    const Eigen::Quaternionf q = best_rotation(a, Eigen::Quaternionf(r[3], r[0], r[1], r[2]));
    r[0] = q.x(), r[1] = q.y(), r[2] = q.z(), r[3] = q.w();
  }
  return offset;
}

template <int D> void recentre_rest_offsets(const Particles<D>& p, ShapeGroups<D>& groups, std::size_t g) {
  float total = 0.0f;
  Vec<D> mean = Vec<D>::Zero();
  for (std::int32_t m = groups.member_begin[g]; m < groups.member_begin[g + 1]; ++m) {
    const float w = p.inverse_mass[groups.members[m]];
    if (w > 0.0f) total += 1.0f / w, mean += row<D>(groups.rest_offset.data(), m) / w;
  }
  if (total <= 0.0f) return;
  mean /= total;
  for (std::int32_t m = groups.member_begin[g]; m < groups.member_begin[g + 1]; ++m)
    row<D>(groups.rest_offset.data(), m) -= mean;
}

namespace {

// Angular momentum (per substep: sum m r x d) of a group's dynamic members about their
// centre of mass, with their inertia about it. 2D keeps the z component in [2]. The centre
// is kept relative to the first member (`origin`), so far from the origin it keeps its precision.
template <int D> struct Spin {
  Vec<3> momentum = Vec<3>::Zero();
  Mat<3> inertia = Mat<3>::Zero();
  Vec<D> origin = Vec<D>::Zero(), centre = Vec<D>::Zero();
  bool valid = false;
};

template <int D> Vec<3> lift(const Vec<D>& v) {
  Vec<3> out = Vec<3>::Zero();
  for (int k = 0; k < D; ++k) out[k] = v[k];
  return out;
}

template <int D>
Spin<D> spin_of(const Particles<D>& p, const ShapeGroups<D>& groups, std::size_t g, bool with_inertia) {
  const std::int32_t begin = groups.member_begin[g], end = groups.member_begin[g + 1];
  Spin<D> spin;
  spin.origin = row<D>(p.position.data(), groups.members[begin]);
  float total = 0.0f;
  Vec<D> moment = Vec<D>::Zero();
  for (std::int32_t m = begin; m < end; ++m) {
    const std::size_t i = groups.members[m];
    const float w = p.inverse_mass[i];
    if (w > 0.0f) total += 1.0f / w, moment += (row<D>(p.position.data(), i) - spin.origin) / w;
  }
  if (total <= 0.0f) return spin;
  spin.centre = moment / total;
  spin.valid = true;
  for (std::int32_t m = begin; m < end; ++m) {
    const std::size_t i = groups.members[m];
    const float w = p.inverse_mass[i];
    if (w <= 0.0f) continue;
    const Vec<3> r = lift<D>(Vec<D>(row<D>(p.position.data(), i) - spin.origin - spin.centre));
    spin.momentum += r.cross(lift<D>(Vec<D>(row<D>(p.displacement.data(), i)))) / w;
    if (with_inertia) spin.inertia += (r.squaredNorm() * Mat<3>::Identity() - r * r.transpose()) / w;
  }
  return spin;
}

// Shape matching is internal to a group, so it must not change the group's angular
// momentum; but each projection pulls the members back onto the rigid shape along the
// chord, not the arc, which takes cos(omega h) of the spin every substep (-3.8% in 5 s at
// 2 rad/s). The pass's own change is given back as a rigid spin of the displacements,
// d += dw x r with I dw = L_before - L_after: linear momentum and positions stay as they are.
template <int D>
void restore_spin(Particles<D>& p, const ShapeGroups<D>& groups, std::size_t g, const Vec<3>& before) {
  const Spin<D> after = spin_of<D>(p, groups, g, true);
  const float scale = after.inertia.trace();
  if (!after.valid || !(scale > 0.0f)) return;
  // Regularised: a collinear (3D) or single-member group has no inertia about some axis.
  const Vec<3> turn = (after.inertia + 1e-6f * scale * Mat<3>::Identity()).ldlt().solve(Vec<3>(before - after.momentum));
  for (std::int32_t m = groups.member_begin[g]; m < groups.member_begin[g + 1]; ++m) {
    const std::size_t i = groups.members[m];
    if (p.inverse_mass[i] <= 0.0f) continue;
    const Vec<3> spin = turn.cross(lift<D>(Vec<D>(row<D>(p.position.data(), i) - after.origin - after.centre)));
    auto d = row<D>(p.displacement.data(), i);
    for (int k = 0; k < D; ++k) d[k] += spin[k];
  }
}

}  // namespace

// A stiffness s per substep spread over n passes: each pass closes 1 - (1 - s)^(1/n) of the
// remaining gap, so the iteration count does not change how stiff a group is.
template <int D> void solve_shape_groups_pass(Particles<D>& p, ShapeGroups<D>& groups, int iterations) {
  for (std::size_t g = 0; g < groups.size(); ++g) {
    const std::int32_t begin = groups.member_begin[g], end = groups.member_begin[g + 1];
    const Vec<D> origin = row<D>(p.position.data(), groups.members[begin]);
    const Vec<D> offset = fit_shape_group<D>(p, groups, g);
    const float s = groups.stiffness[g];
    const float fraction = s >= 1.0f ? 1.0f : 1.0f - std::pow(1.0f - s, 1.0f / static_cast<float>(iterations));
    const Mat<D> rotation = rotation_of<D>(groups, g);
    // Goal minus position, relative to the first member (exact differences of nearby floats,
    // so a body far from the origin keeps its precision).
    auto to_goal = [&](std::int32_t m) {
      const Vec<D> relative = row<D>(p.position.data(), groups.members[m]) - origin;
      return Vec<D>(offset + rotation * row<D>(groups.rest_offset.data(), m) - relative);
    };
    // In exact arithmetic the corrections have zero mass-weighted mean (momentum is kept).
    // In float they do not quite (offsets are centred only to rounding), and the same
    // residual every pass would accelerate a resting body; so the mean is removed.
    float total = 0.0f;
    Vec<D> mean = Vec<D>::Zero();
    for (std::int32_t m = begin; m < end; ++m) {
      const float w = p.inverse_mass[groups.members[m]];
      if (w > 0.0f) total += 1.0f / w, mean += to_goal(m) / w;
    }
    if (total <= 0.0f) continue;
    mean /= total;
    const Vec<3> spin_before = spin_of<D>(p, groups, g, false).momentum;
    for (std::int32_t m = begin; m < end; ++m) {
      const std::size_t i = groups.members[m];
      if (p.inverse_mass[i] > 0.0f) move_particle<D>(p, i, fraction * (to_goal(m) - mean));
    }
    restore_spin<D>(p, groups, g, spin_before);
  }
}

namespace {

// How near two members' spheres count as touching at rest: gaps up to 10% of their radii
// (a packed body's neighbours sit at float noise from touching, or a little apart).
constexpr double kTouchingReach = 1.1;

// Exclusion keys (sorted) of the members whose spheres touch in `shape` (D floats each):
// sweep and prune along x, in double so the pairs do not depend on rounding near contact.
template <int D>
std::vector<std::uint64_t> touching_pairs(const Particles<D>& p, const std::int32_t* rows, const float* shape,
                                          std::size_t count) {
  std::vector<std::size_t> order(count);
  std::iota(order.begin(), order.end(), std::size_t{0});
  auto reach = [&](std::size_t m) { return kTouchingReach * p.radius[rows[m]]; };
  auto low = [&](std::size_t m) { return double(shape[m * D]) - reach(m); };
  std::sort(order.begin(), order.end(), [&](std::size_t i, std::size_t j) { return low(i) < low(j); });
  std::vector<std::uint64_t> keys;
  for (std::size_t s = 0; s < count; ++s) {
    const std::size_t i = order[s];
    const double high = double(shape[i * D]) + reach(i);
    for (std::size_t t = s + 1; t < count && low(order[t]) <= high; ++t) {
      const std::size_t j = order[t];
      double squared = 0.0;
      for (int c = 0; c < D; ++c) {
        const double d = double(shape[i * D + c]) - double(shape[j * D + c]);
        squared += d * d;
      }
      if (std::sqrt(squared) <= reach(i) + reach(j)) keys.push_back(pair_key(p.ids.id_of(rows[i]), p.ids.id_of(rows[j])));
    }
  }
  std::sort(keys.begin(), keys.end());
  return keys;
}

}  // namespace

template <int D> std::int64_t World<D>::add_shape_groups(const ShapeGroupBatch<D>& batch) {
  const std::size_t group_count = batch.count;
  const std::int64_t *sizes = batch.sizes, *ids = batch.ids;
  const float *stiffnesses = batch.stiffnesses, *rest_offsets = batch.rest_offsets, *rotations = batch.rotations;
  const std::uint8_t* collide_within = batch.collide_within;
  auto stiffness = [&](std::size_t g) { return stiffnesses ? stiffnesses[g] : 1.0f; };
  std::size_t total = 0;
  for (std::size_t g = 0; g < group_count; ++g) {
    require(sizes[g] >= 1, element("sizes", g) + " must be >= 1, got " + std::to_string(sizes[g]));
    require(std::isfinite(stiffness(g)) && stiffness(g) >= 0.0f && stiffness(g) <= 1.0f,
            element("stiffness", g) + " must be in [0, 1], got " + number(stiffness(g)));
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
            "ids of shape group " + std::to_string(g) + " must not repeat a particle");
    bool dynamic = false;
    for (std::int32_t r : sorted) dynamic = dynamic || particles_.inverse_mass[r] > 0.0f;
    require(dynamic, "ids of shape group " + std::to_string(g) + " must include a dynamic particle");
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
    s.stiffness.push_back(stiffness(g));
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
  const std::size_t pairs_before = s.exclusions.size();
  for (std::size_t g = 0, at = 0; g < group_count; at += static_cast<std::size_t>(sizes[g]), ++g) {
    if (!(collide_within && !collide_within[g])) {
      s.exclusion_begin.push_back(static_cast<std::int32_t>(s.exclusions.size()));
      continue;
    }
    // Touching at rest: in the rest shape given, or else where the members are now.
    const float* shape = rest_offsets ? rest_offsets + at * D : nullptr;
    std::vector<float> now;
    if (!shape) {
      for (std::size_t m = at; m < at + static_cast<std::size_t>(sizes[g]); ++m)
        for (int c = 0; c < D; ++c) now.push_back(particles_.position[rows[m] * D + c]);
      shape = now.data();
    }
    const std::vector<std::uint64_t> pairs =
        touching_pairs<D>(particles_, rows.data() + at, shape, static_cast<std::size_t>(sizes[g]));
    for (std::uint64_t key : pairs) {
      particles_.has_exclusions[particles_.ids.index_of(static_cast<std::int64_t>(key >> 32))] = 1;
      particles_.has_exclusions[particles_.ids.index_of(static_cast<std::int64_t>(key & 0xffffffffu))] = 1;
    }
    s.exclusions.insert(s.exclusions.end(), pairs.begin(), pairs.end());
    s.exclusion_begin.push_back(static_cast<std::int32_t>(s.exclusions.size()));
  }
  if (s.exclusions.size() != pairs_before) rebuild_excluded();  // these groups keep pairs apart
  wake_all();  // an edit may move what sleeps
  return s.ids.append(group_count);
}

template <int D> void World<D>::remove_shape_groups(const std::int64_t* ids, std::size_t count) {
  const std::size_t pairs = constraints_.shapes.exclusions.size();
  constraints_.shapes.remove_rows(keep_all_but(constraints_.shapes.ids, ids, count, "ids", "shape group"),
                                  std::vector<std::int64_t>(constraints_.shapes.members.size(), 0));
  if (constraints_.shapes.exclusions.size() != pairs) rebuild_excluded();  // a released group had pairs
  forget_frame_start();
  wake_all();  // an edit may move what sleeps
}

template <int D> void ShapeGroups<D>::remove_rows(const std::vector<bool>& keep, std::vector<std::int64_t> member_keep) {
  std::vector<std::int32_t> begin{0};
  for (std::size_t g = 0; g < size(); ++g) {
    std::int32_t count = 0;
    for (std::int32_t m = member_begin[g]; m < member_begin[g + 1]; ++m) {
      if (!keep[g]) member_keep[m] = -1;
      count += member_keep[m] >= 0;
    }
    if (keep[g]) begin.push_back(begin.back() + count);
  }
  const std::vector<std::int64_t> group_remap = ids.compact(keep);
  compact_rows(members, member_keep);
  compact_rows(rest_offset, member_keep, D);
  compact_rows(stiffness, group_remap);
  compact_rows(rotation, group_remap, rotation_width);
  compact_rows(center, group_remap, D);
  member_begin = begin;
  // A removed member's pairs stay with a kept group: its id is never issued again.
  const RangeCompactor by_exclusions{exclusion_begin, keep};
  by_exclusions.items(exclusions, 1);
  by_exclusions.offsets();
}

template <int D>
void ShapeGroups<D>::follow_particles(const std::vector<std::int64_t>& remap, const Particles<D>& particles) {
  std::vector<std::int64_t> member_keep(members.size());
  std::vector<bool> lost(size(), false), keep(size(), false);
  for (std::size_t g = 0; g < size(); ++g) {
    for (std::int32_t m = member_begin[g]; m < member_begin[g + 1]; ++m) {
      const std::int64_t row = remap[members[m]];
      members[m] = static_cast<std::int32_t>(row);
      member_keep[m] = row;
      lost[g] = lost[g] || row < 0;
      keep[g] = keep[g] || (row >= 0 && particles.inverse_mass[row] > 0.0f);
    }
  }
  remove_rows(keep, member_keep);
  for (std::size_t g = 0, kept = 0; g < lost.size(); ++g) {
    if (!keep[g]) continue;
    if (lost[g]) recentre_rest_offsets<D>(particles, *this, kept);  // kept = its row now
    ++kept;
  }
}

template <int D> void ShapeGroups<D>::check_snapshot_layout(std::size_t particles) const {
  using namespace snapshot;
  const std::size_t g = stiffness.size();
  require_size(member_begin, g + 1, "member_begin");
  require_offsets(member_begin, members.size(), "member_begin");
  require_rows(members, particles, "a shape group");
  require_size(rest_offset, members.size() * D, "rest_offset");
  require_ids(ids, g, "shape groups");
  require_size(exclusion_begin, g + 1, "exclusion_begin");
  require_offsets(exclusion_begin, exclusions.size(), "exclusion_begin");
  require_all(rest_offset, finite, "rest_offset");
  require_all(stiffness, [](float k) { return k >= 0.0f && k <= 1.0f; }, "stiffness");
}

template <int D> void ShapeGroups<D>::check_snapshot_state(const ShapeGroups& state) const {
  using namespace snapshot;
  require_size(state.rotation, size() * rotation_width, "rotation");
  require_size(state.center, size() * D, "center");
  require_all(state.rotation, finite, "rotation");
}

template void recentre_rest_offsets<2>(const Particles<2>&, ShapeGroups<2>&, std::size_t);
template void recentre_rest_offsets<3>(const Particles<3>&, ShapeGroups<3>&, std::size_t);
template Vec<2> fit_shape_group<2>(const Particles<2>&, ShapeGroups<2>&, std::size_t);
template Vec<3> fit_shape_group<3>(const Particles<3>&, ShapeGroups<3>&, std::size_t);
template void solve_shape_groups_pass<2>(Particles<2>&, ShapeGroups<2>&, int);
template void solve_shape_groups_pass<3>(Particles<3>&, ShapeGroups<3>&, int);
template struct ShapeGroups<2>;
template struct ShapeGroups<3>;
template std::int64_t World<2>::add_shape_groups(const ShapeGroupBatch<2>&);
template std::int64_t World<3>::add_shape_groups(const ShapeGroupBatch<3>&);
template void World<2>::remove_shape_groups(const std::int64_t*, std::size_t);
template void World<3>::remove_shape_groups(const std::int64_t*, std::size_t);

}  // namespace verletpp
