// Angle constraints: adding them (with their checks), removing them, and their XPBD pass
// in stage 3 (on the angle at a vertex, Gauss-Seidel in colour order).
#include <cmath>
#include <stdexcept>

#include "colouring.h"
#include "constraint_passes.h"
#include "snapshot_checks.h"
#include "validate.h"
#include "verletpp/world.h"

namespace verletpp {
namespace {

constexpr float kTwoPi = 2.0f * kPi;

/// The angle at b and its gradients with respect to a and c (the one for b is -(ga + gc),
/// since the angle does not change when all three move together).
template <int D> struct AngleAt {
  float angle = 0.0f;
  Vec<D> ga, gc;
  bool valid = false;
};

// 2D: theta = atan2(u x v, u . v) with u = a - b, v = c - b; d theta / d v = perp(v) / |v|^2
// and d theta / d u = -perp(u) / |u|^2, perp rotating a quarter turn counter-clockwise.
// 3D: theta = atan2(|u x v|, u . v). Moving a along e_u, the unit vector perpendicular to
// u in the plane and pointing at v, closes the angle: d theta / d a = -e_u / |u|, with
// e_u = (v^ - cos theta u^) / sin theta, and the same for c. At sin theta = 0 (straight or
// folded) the plane is undefined: a fixed direction p perpendicular to the arms (+y made
// perpendicular, or +x when the arms are vertical) chooses it, so that a straight row told
// to bend bends towards p (e_u = e_v = p) and a folded one opens (e_u = p, e_v = -p).
template <int D> AngleAt<D> angle_at(const Vec<D>& u, const Vec<D>& v) {
  AngleAt<D> r;
  if constexpr (D == 2) {
    const float uu = u.squaredNorm(), vv = v.squaredNorm();
    if (uu <= 0.0f || vv <= 0.0f) return r;
    r.angle = angle_between<2>(u, v);
    r.ga = Vec<D>(u.y(), -u.x()) / uu;
    r.gc = Vec<D>(-v.y(), v.x()) / vv;
  } else {
    const float lu = u.norm(), lv = v.norm();
    if (lu <= 0.0f || lv <= 0.0f) return r;
    const Vec<D> nu = u / lu, nv = v / lv;
    const float cosine = nu.dot(nv), sine = nu.cross(nv).norm();
    r.angle = std::atan2(sine, cosine);
    if (sine >= 1e-6f) {
      r.ga = -(nv - cosine * nu) / (lu * sine);
      r.gc = -(nu - cosine * nv) / (lv * sine);
    } else {
      Vec<D> p = fallback_normal<D>() - nu.y() * nu;
      if (p.squaredNorm() < 0.01f) p = Vec<D>::UnitX() - nu.x() * nu;
      p.normalize();
      r.ga = -p / lu;
      r.gc = (cosine < 0.0f ? -p : p) / lv;
    }
  }
  r.valid = true;
  return r;
}

// How far the angle lies outside [min, max] (0 inside), signed like the angle. In 2D the
// range is measured around the circle from its middle, so a rest angle of pi (a straight
// chain) does not jump by 2 pi when the angle crosses from pi to -pi.
template <int D> float limit_violation(float angle, float min, float max) {
  if constexpr (D == 2) {
    const float half = 0.5f * (max - min);
    const float from_middle = std::remainder(angle - 0.5f * (min + max), kTwoPi);
    if (from_middle > half) return from_middle - half;
    if (from_middle < -half) return from_middle + half;
    return 0.0f;
  } else {
    if (angle > max) return angle - max;
    if (angle < min) return angle - min;
    return 0.0f;
  }
}

template <int D> void project_angle(Particles<D>& p, AngleConstraints& c, std::size_t k, float alpha) {
  const std::size_t a = c.a[k], b = c.b[k], v = c.c[k];
  const float wa = p.inverse_mass[a], wb = p.inverse_mass[b], wc = p.inverse_mass[v];
  const Vec<D> xb = row<D>(p.position.data(), b);
  const Vec<D> arm_a = row<D>(p.position.data(), a) - xb, arm_c = row<D>(p.position.data(), v) - xb;
  const AngleAt<D> at = angle_at<D>(arm_a, arm_c);
  if (!at.valid) return;
  const float violation = limit_violation<D>(at.angle, c.min_angle[k], c.max_angle[k]);
  if (violation == 0.0f) return;
  const Vec<D> gb = -(at.ga + at.gc);
  const float denominator = wa * at.ga.squaredNorm() + wb * gb.squaredNorm() + wc * at.gc.squaredNorm() + alpha;
  if (denominator <= 0.0f) return;
  const float dlambda = (-violation - alpha * c.lambda[k]) / denominator;
  c.lambda[k] += dlambda;
  move_particle<D>(p, a, (wa * dlambda) * at.ga);
  move_particle<D>(p, b, (wb * dlambda) * gb);
  move_particle<D>(p, v, (wc * dlambda) * at.gc);
  // A straight-line step turns an arm and lengthens it by about |step|^2 / (2 |arm|): harmless
  // once, but constraints that disagree (two targets on one joint) would lengthen it every
  // pass until it explodes. Each arm goes back to its length, shared between its ends by
  // inverse mass as a distance constraint would (so momentum is kept): the correction turns
  // the arms and never stretches them.
  auto keep_length = [&](std::size_t end, float w_end, float length) {
    if (w_end + wb <= 0.0f) return;
    const Vec<D> arm = row<D>(p.position.data(), end) - row<D>(p.position.data(), b);
    const float now = arm.norm();
    if (now <= 0.0f) return;
    const Vec<D> stretch = ((length / now - 1.0f) / (w_end + wb)) * arm;
    move_particle<D>(p, end, w_end * stretch);
    move_particle<D>(p, b, -wb * stretch);
  };
  keep_length(a, wa, arm_a.norm());
  keep_length(v, wc, arm_c.norm());
}

}  // namespace

template <int D> void solve_angles_pass(Particles<D>& p, AngleConstraints& c, float inverse_h2, int threads) {
  if (c.solve_order.dirty) {
    colour_rows(c.solve_order, c.size(), 3, p.size(), [&](std::size_t k, int j) {
      return static_cast<std::size_t>(j == 0 ? c.a[k] : j == 1 ? c.b[k] : c.c[k]);
    });
  }
  for_each_coloured(c.solve_order, threads, [&](std::int64_t s) {
    const std::size_t k = static_cast<std::size_t>(c.solve_order.order[s]);
    project_angle<D>(p, c, k, c.compliance[k] * inverse_h2);
  });
}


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

}  // namespace

template <int D> std::int64_t World<D>::add_angle_constraints(const AngleConstraintBatch& batch) {
  const std::size_t count = batch.count;
  const std::int64_t *a = batch.a, *b = batch.b, *c = batch.c;
  const float *min_angles = batch.min_angles, *max_angles = batch.max_angles, *compliances = batch.compliances;
  require((min_angles == nullptr) == (max_angles == nullptr), "min_angle and max_angle must be given together");
  std::vector<std::int32_t> ra(count), rb(count), rc(count);
  for (std::size_t k = 0; k < count; ++k) {
    ra[k] = static_cast<std::int32_t>(particle_row(a[k], "a", k));
    rb[k] = static_cast<std::int32_t>(particle_row(b[k], "b", k));
    rc[k] = static_cast<std::int32_t>(particle_row(c[k], "c", k));
    require(ra[k] != rb[k] && rb[k] != rc[k] && ra[k] != rc[k],
            "angle constraint " + std::to_string(k) + " must join three different particles");
    if (compliances) require_compliance(compliances[k], element("compliance", k));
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
    s.compliance.push_back(compliances ? compliances[k] : 0.0f);
  }
  s.lambda.resize(s.size(), 0.0f);
  s.solve_order.dirty = true;
  wake_all();  // an edit may move what sleeps
  return s.ids.append(count);
}

template <int D> void World<D>::remove_angle_constraints(const std::int64_t* ids, std::size_t count) {
  constraints_.angles.remove_rows(keep_all_but(constraints_.angles.ids, ids, count, "ids", "angle constraint"));
  wake_all();  // an edit may move what sleeps
}

void AngleConstraints::remove_rows(const std::vector<bool>& keep) {
  const std::vector<std::int64_t> remap = ids.compact(keep);
  for (auto* v : {&a, &b, &c}) compact_rows(*v, remap);
  for (auto* v : {&min_angle, &max_angle, &compliance, &lambda}) compact_rows(*v, remap);
  solve_order.dirty = true;
}

void AngleConstraints::follow_particles(const std::vector<std::int64_t>& remap) {
  std::vector<bool> keep(size());
  for (std::size_t k = 0; k < size(); ++k)
    keep[k] = remap_rows(&a[k], 1, remap) & remap_rows(&b[k], 1, remap) & remap_rows(&c[k], 1, remap);
  remove_rows(keep);
}

void AngleConstraints::check_snapshot_layout(std::size_t particles) const {
  using namespace snapshot;
  const std::size_t k = a.size();
  require_size(b, k, "angle b"), require_size(c, k, "angle c"), require_size(min_angle, k, "min_angle");
  require_size(max_angle, k, "max_angle"), require_size(compliance, k, "angle compliance");
  require_rows(a, particles, "an angle constraint"), require_rows(b, particles, "an angle constraint");
  require_rows(c, particles, "an angle constraint");
  require_ids(ids, k, "angle constraints");
  require_all(min_angle, finite, "min_angle"), require_all(max_angle, finite, "max_angle");
  require_all(compliance, finite_at_least_0, "angle compliance");
}

template void solve_angles_pass<2>(Particles<2>&, AngleConstraints&, float, int);
template void solve_angles_pass<3>(Particles<3>&, AngleConstraints&, float, int);
template std::int64_t World<2>::add_angle_constraints(const AngleConstraintBatch&);
template std::int64_t World<3>::add_angle_constraints(const AngleConstraintBatch&);
template void World<2>::remove_angle_constraints(const std::int64_t*, std::size_t);
template void World<3>::remove_angle_constraints(const std::int64_t*, std::size_t);

}  // namespace verletpp
