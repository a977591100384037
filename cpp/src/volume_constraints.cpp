// Area (2D) and volume (3D) constraints: adding them (with the checks that the boundary is
// closed), removing them, and their XPBD pass in stage 3 on the measure the boundary encloses.
#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <unordered_map>

#include "constraint_passes.h"
#include "snapshot_checks.h"
#include "validate.h"
#include "verletpp/world.h"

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

namespace {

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

template <int D> void World<D>::remove_volume_constraints(const std::int64_t* ids, std::size_t count) {
  constraints_.volumes.remove_rows(keep_all_but(constraints_.volumes.ids, ids, count, "ids", "volume constraint"), D);
  wake_all();  // an edit may move what sleeps
}

void VolumeConstraints::remove_rows(const std::vector<bool>& keep, int dimension) {
  const std::vector<std::int64_t> remap = ids.compact(keep);
  const RangeCompactor by_members{member_begin, keep}, by_faces{face_begin, keep};
  by_members.items(members, 1);
  by_faces.items(faces, static_cast<std::size_t>(dimension));
  by_members.offsets();
  by_faces.offsets();
  for (auto* v : {&rest_volume, &pressure, &compliance, &lambda}) compact_rows(*v, remap);
}

void VolumeConstraints::follow_particles(const std::vector<std::int64_t>& remap, int dimension) {
  std::vector<bool> keep(size());
  for (std::size_t k = 0; k < size(); ++k)
    keep[k] = remap_rows(members.data() + member_begin[k], member_begin[k + 1] - member_begin[k], remap);
  remove_rows(keep, dimension);
}

void VolumeConstraints::check_snapshot_layout(std::size_t particles, int dimension) const {
  using namespace snapshot;
  const std::size_t c = rest_volume.size(), per_face = static_cast<std::size_t>(dimension);
  require_size(pressure, c, "pressure"), require_size(compliance, c, "volume compliance");
  require_size(member_begin, c + 1, "member_begin"), require_size(face_begin, c + 1, "face_begin");
  require_offsets(member_begin, members.size(), "member_begin");
  if (faces.size() % per_face != 0) fail("volume faces are malformed");
  require_offsets(face_begin, faces.size() / per_face, "face_begin");  // counts faces, D entries each
  require_rows(members, particles, "a volume constraint");
  for (std::size_t q = 0; q < c; ++q)
    for (std::size_t f = per_face * face_begin[q]; f < per_face * face_begin[q + 1]; ++f)
      if (faces[f] < 0 || faces[f] >= member_begin[q + 1] - member_begin[q]) fail("a volume face is out of range");
  require_ids(ids, c, "volume constraints");
  for (const auto* values : {&rest_volume, &pressure, &compliance}) require_all(*values, finite_at_least_0, "a volume constraint");
}

template float enclosed_volume<2>(const Particles<2>&, const VolumeConstraints&, std::size_t);
template float enclosed_volume<3>(const Particles<3>&, const VolumeConstraints&, std::size_t);
template void solve_volumes_pass<2>(Particles<2>&, VolumeConstraints&, float);
template void solve_volumes_pass<3>(Particles<3>&, VolumeConstraints&, float);
template std::int64_t World<2>::add_volume_constraint(std::size_t, const std::int64_t*, float, float, const float*);
template std::int64_t World<3>::add_volume_constraint(std::size_t, const std::int64_t*, float, float, const float*);
template std::vector<float> World<2>::enclosed_volumes() const;
template std::vector<float> World<3>::enclosed_volumes() const;
template void World<2>::remove_volume_constraints(const std::int64_t*, std::size_t);
template void World<3>::remove_volume_constraints(const std::int64_t*, std::size_t);

}  // namespace verletpp
