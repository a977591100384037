// Stage 3, area and volume constraints: XPBD on the measure enclosed by a closed boundary.
#include "constraint_passes.h"

namespace verletpp {
namespace {

// The enclosed measure is a sum over boundary faces of the signed simplex they span with
// any fixed point o (the first member, for precision far from the origin):
//   2D, edge (p, q):          A_f = 1/2 (p - o) x (q - o)
//   3D, triangle (p, q, r):   V_f = 1/6 (p - o) . ((q - o) x (r - o))
// and its gradient per vertex: 2D 1/2 (q_y, -q_x) for p and 1/2 (-p_y, p_x) for q;
// 3D 1/6 q x r, 1/6 r x p, 1/6 p x q (relative vectors). For a closed boundary o drops out.
template <int D>
float measure(const Particles<D>& p, const VolumeConstraints& c, std::size_t k, float* gradient) {
  const std::int32_t* members = c.members.data() + c.member_begin[k];
  const Vec<D> origin = row<D>(p.position.data(), members[0]);
  auto at = [&](std::int32_t local) { return Vec<D>(row<D>(p.position.data(), members[local]) - origin); };
  float total = 0.0f;
  for (std::int32_t f = c.face_begin[k]; f < c.face_begin[k + 1]; ++f) {
    const std::int32_t* face = c.faces.data() + static_cast<std::size_t>(f) * D;
    if constexpr (D == 2) {
      const Vec<2> a = at(face[0]), b = at(face[1]);
      total += 0.5f * (a.x() * b.y() - a.y() * b.x());
      if (gradient) {
        row<2>(gradient, face[0]) += 0.5f * Vec<2>(b.y(), -b.x());
        row<2>(gradient, face[1]) += 0.5f * Vec<2>(-a.y(), a.x());
      }
    } else {
      const Vec<3> a = at(face[0]), b = at(face[1]), d = at(face[2]);
      total += a.dot(b.cross(d)) / 6.0f;
      if (gradient) {
        row<3>(gradient, face[0]) += b.cross(d) / 6.0f;
        row<3>(gradient, face[1]) += d.cross(a) / 6.0f;
        row<3>(gradient, face[2]) += a.cross(b) / 6.0f;
      }
    }
  }
  return total;
}

}  // namespace

template <int D> float enclosed_volume(const Particles<D>& p, const VolumeConstraints& c, std::size_t k) {
  return measure<D>(p, c, k, nullptr);
}

// C = V - pressure V_rest; dlambda = (-C - alpha lambda) / (sum_i w_i |grad_i|^2 + alpha).
template <int D> void solve_volumes_pass(Particles<D>& p, VolumeConstraints& c, float inverse_h2) {
  for (std::size_t k = 0; k < c.size(); ++k) {
    const std::int32_t begin = c.member_begin[k], count = c.member_begin[k + 1] - begin;
    c.gradient.assign(static_cast<std::size_t>(count) * D, 0.0f);
    const float violation = measure<D>(p, c, k, c.gradient.data()) - c.pressure[k] * c.rest_volume[k];
    const float alpha = c.compliance[k] * inverse_h2;
    float denominator = alpha;
    for (std::int32_t m = 0; m < count; ++m)
      denominator += p.inverse_mass[c.members[begin + m]] * row<D>(c.gradient.data(), m).squaredNorm();
    if (denominator <= 0.0f) continue;
    const float dlambda = (-violation - alpha * c.lambda[k]) / denominator;
    c.lambda[k] += dlambda;
    for (std::int32_t m = 0; m < count; ++m) {
      const std::size_t i = c.members[begin + m];
      move_particle<D>(p, i, (p.inverse_mass[i] * dlambda) * Vec<D>(row<D>(c.gradient.data(), m)));
    }
  }
}

template float enclosed_volume<2>(const Particles<2>&, const VolumeConstraints&, std::size_t);
template float enclosed_volume<3>(const Particles<3>&, const VolumeConstraints&, std::size_t);
template void solve_volumes_pass<2>(Particles<2>&, VolumeConstraints&, float);
template void solve_volumes_pass<3>(Particles<3>&, VolumeConstraints&, float);

}  // namespace verletpp
