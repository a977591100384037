// Stage 3, shape matching: each group is pulled toward its rest shape moved by the
// best-fit rigid motion of its current positions (Mueller et al. 2005).
#include <Eigen/Geometry>
#include <cmath>

#include "constraint_passes.h"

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

template void recentre_rest_offsets<2>(const Particles<2>&, ShapeGroups<2>&, std::size_t);
template void recentre_rest_offsets<3>(const Particles<3>&, ShapeGroups<3>&, std::size_t);
template Vec<2> fit_shape_group<2>(const Particles<2>&, ShapeGroups<2>&, std::size_t);
template Vec<3> fit_shape_group<3>(const Particles<3>&, ShapeGroups<3>&, std::size_t);
template void solve_shape_groups_pass<2>(Particles<2>&, ShapeGroups<2>&, int);
template void solve_shape_groups_pass<3>(Particles<3>&, ShapeGroups<3>&, int);

}  // namespace verletpp
