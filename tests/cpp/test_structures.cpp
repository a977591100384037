// Stage 3 beyond distances: angles, shape matching, volumes; and contact events.
#include <cmath>

#include "check.h"
#include "world_helpers.h"

using namespace verletpp;

namespace {

constexpr float kPi = 3.14159265f;

// Kinematic (-1, 0) and (0, 0), a free unit mass at (1, 0) on a rigid link.
World<2> horizontal_arm(float compliance) {
  WorldSettings s;
  s.substeps = 16;
  s.iterations = 8;
  s.damping = 5.0f;
  World<2> world(s);
  const std::vector<float> x{-1, 0, 0, 0, 1, 0}, r(3, 0.05f), w{0, 0, 1};
  const std::vector<std::uint32_t> m(3, 0);
  world.add_particles(3, x.data(), r.data(), w.data(), m.data());
  const std::int64_t a = 0, b = 1, c = 2;
  const float rest = 1.0f;
  world.add_distance_constraints({1, &b, &c, &rest});
  world.add_angle_constraints({1, &a, &b, &c, nullptr, nullptr, &compliance});
  return world;
}

}  // namespace

// The joint carries the torque m g L and so bends by compliance * m g L (small angles).
TEST(angle_compliance_bends_by_torque_times_compliance) {
  const float compliance = 2e-3f;
  World<2> world = horizontal_arm(compliance);
  CHECK_NEAR(world.angle_constraints().min_angle[0], kPi, 1e-6);  // the current angle, held
  world.step(1.0f / 60.0f, 240);
  const float* x = world.particles().position.data();
  const float bend = std::atan2(-x[5], x[4]);  // below the horizontal
  CHECK_NEAR(bend, compliance * 9.81f, 0.05f * compliance * 9.81f);
}

// Positions that are the rest shape turned and moved: the fit finds the motion exactly.
TEST(shape_fit_recovers_rotation_and_centre) {
  WorldSettings s;
  s.gravity = {0, 0, 0};
  World<2> world(s);
  const std::vector<float> x{0, 0, 1, 0, 1, 2, -0.5f, 1};
  const std::vector<float> r(4, 0.1f), w{1.0f, 0.5f, 2.0f, 1.0f};
  const std::vector<std::uint32_t> m(4, 0);
  world.add_particles(4, x.data(), r.data(), w.data(), m.data());
  const std::vector<std::int64_t> ids{0, 1, 2, 3};
  const std::int64_t size = 4;
  const float stiffness = 0.0f;  // watch only
  world.add_shape_groups({1, &size, ids.data(), &stiffness});
  const float angle = 2.5f, c = std::cos(angle), sn = std::sin(angle);
  const ShapeGroups<2>& g = world.shape_groups();
  float* p = world.particles().position.data();
  for (int i = 0; i < 4; ++i) {
    const float qx = g.rest_offset[2 * i], qy = g.rest_offset[2 * i + 1];
    p[2 * i] = 10.0f + c * qx - sn * qy;
    p[2 * i + 1] = -3.0f + sn * qx + c * qy;
  }
  world.step(1.0f / 60.0f);
  CHECK_NEAR(g.rotation[0], angle, 1e-5);
  CHECK_NEAR(g.center[0], 10.0, 1e-5);
  CHECK_NEAR(g.center[1], -3.0, 1e-5);
}

// A ring squashed flat on one side gets its area back within a frame.
TEST(ring_area_is_restored) {
  WorldSettings s;
  s.gravity = {0, 0, 0};
  World<2> world(s);
  const int n = 16;
  std::vector<float> x;
  for (int i = 0; i < n; ++i) x.insert(x.end(), {std::cos(2 * kPi * i / n), std::sin(2 * kPi * i / n)});
  test::add<2>(world, x, 0.1f);
  std::vector<std::int64_t> faces;
  for (int i = 0; i < n; ++i) faces.insert(faces.end(), {i, (i + 1) % n});
  world.add_volume_constraint(n, faces.data(), 1.0f, 0.0f);
  const float rest = world.volume_constraints().rest_volume[0];
  CHECK_NEAR(rest, 0.5f * n * std::sin(2 * kPi / n), 1e-5);  // the polygon's area
  float* p = world.particles().position.data();
  for (int i = 0; i < n / 2; ++i) p[2 * i + 1] *= 0.5f;
  world.refresh_previous_positions();
  world.step(1.0f / 60.0f);
  CHECK_NEAR(world.enclosed_volumes()[0], rest, 1e-4 * rest);
}

// Two rings, each with a shape group and an angle constraint. Removing a particle of the
// first drops its ring's area and angle constraints, chips its group (re-centred), and
// leaves the second ring's structures exactly as they were, on their new rows.
TEST(removal_drops_or_shrinks_only_what_lost_a_particle) {
  WorldSettings s;
  s.gravity = {0, 0, 0};
  World<2> world(s);
  std::vector<float> x;
  for (int ring = 0; ring < 2; ++ring)
    for (int i = 0; i < 6; ++i) x.insert(x.end(), {5.0f * ring + std::cos(kPi * i / 3), std::sin(kPi * i / 3)});
  test::add<2>(world, x, 0.1f);
  for (std::int64_t first : {0, 6}) {
    std::vector<std::int64_t> faces, members;
    for (int i = 0; i < 6; ++i) faces.insert(faces.end(), {first + i, first + (i + 1) % 6}), members.push_back(first + i);
    world.add_volume_constraint(6, faces.data(), 1.0f, 0.0f);
    const std::int64_t size = 6;
    const float stiffness = 1.0f;
    world.add_shape_groups({1, &size, members.data(), &stiffness});
    const std::int64_t a = first, b = first + 1, c = first + 2;
    world.add_angle_constraints({1, &a, &b, &c, nullptr, nullptr, &stiffness});
  }
  const std::vector<float> second_offsets(world.shape_groups().rest_offset.begin() + 12, world.shape_groups().rest_offset.end());
  const float second_rest = world.volume_constraints().rest_volume[1];
  const std::int64_t gone = 1;
  world.remove_particles(&gone, 1);

  const VolumeConstraints& v = world.volume_constraints();
  CHECK(v.size() == 1 && v.rest_volume[0] == second_rest);
  CHECK(v.member_begin.size() == 2 && v.members.size() == 6 && v.members[0] == 5);  // particle 6 is row 5 now
  CHECK(v.face_begin.back() == 6 && v.faces.size() == 12);
  const AngleConstraints& angles = world.angle_constraints();
  CHECK(angles.size() == 1 && angles.a[0] == 5 && angles.b[0] == 6 && angles.c[0] == 7);
  const ShapeGroups<2>& g = world.shape_groups();
  CHECK(g.size() == 2 && g.member_begin[1] == 5 && g.member_begin[2] == 11);
  CHECK(std::vector<float>(g.rest_offset.begin() + 10, g.rest_offset.end()) == second_offsets);
  float mx = 0, my = 0;
  for (int m = 0; m < 5; ++m) mx += g.rest_offset[2 * m], my += g.rest_offset[2 * m + 1];
  CHECK_NEAR(mx, 0.0, 1e-6);
  CHECK_NEAR(my, 0.0, 1e-6);
  world.step(1.0f / 60.0f, 30);  // the chipped group keeps its place
  const float* p = world.particles().position.data();
  float cx = 0, start = 0;
  for (int i = 0; i < 5; ++i) cx += p[2 * i] / 5, start += x[2 * (i < 1 ? i : i + 1)] / 5;
  CHECK_NEAR(cx, start, 1e-5);  // where the five kept particles started, on average
}

TEST(contact_events_report_begin_and_end) {
  WorldSettings s;
  s.gravity = {0, 0, 0};
  s.contact_events = true;
  World<3> world(s);
  test::add<3>(world, {0, 0, 0, 0.45f, 0, 0, 5, 0, 0}, 0.25f);
  world.update_contact_events();  // the state before any step
  const ContactEvents<3>& e = world.contact_events();
  CHECK(e.size() == 1 && e.pairs[0] == 0 && e.pairs[1] == 1);
  CHECK(e.began.size() == 2 && e.ended.empty());
  CHECK_NEAR(e.normals[0], -1.0, 1e-6);  // from particle 1 to particle 0
  // Moving apart at 0.1 m/s, so that they end apart by a clear gap: a pair pushed out only
  // by the overlap can come to rest an ulp inside touching, which still counts.
  const std::int64_t ids[2] = {0, 1};
  const double apart[6] = {-0.05, 0, 0, 0.05, 0, 0};
  world.set_velocities(ids, 2, apart);
  int ended = 0, began = 0;
  for (int frame = 0; frame < 30; ++frame) {  // pushed apart: the contact ends once
    world.step(1.0f / 60.0f);
    ended += static_cast<int>(world.contact_events().ended.size() / 2);
    began += static_cast<int>(world.contact_events().began.size() / 2);
  }
  CHECK(world.contact_events().size() == 0);
  CHECK(ended == 1 && began == 0);
}

// A chain hung from a kinematic anchor with long-range attachments: cutting a link by id
// drops exactly the attachments whose path crossed it, and the rest stay.
TEST(cutting_a_link_drops_the_attachments_across_it) {
  World<2> world;
  std::vector<float> x;
  for (int k = 0; k <= 6; ++k) x.insert(x.end(), {0.0f, -0.5f * k});
  const std::vector<float> r(7, 0.05f), w{0, 1, 1, 1, 1, 1, 1};
  const std::vector<std::uint32_t> m(7, 0);
  world.add_particles(7, x.data(), r.data(), w.data(), m.data());
  std::vector<std::int64_t> a, b;
  for (int k = 0; k < 6; ++k) a.push_back(k), b.push_back(k + 1);
  const std::int64_t first_link = world.add_distance_constraints({6, a.data(), b.data()});
  // Attachments anchor -> particle k (k = 2..6), spanning links 0 .. k-1.
  std::vector<std::int64_t> anchor(5, 0), far, path_first(5, first_link), path_last;
  std::vector<float> rest;
  for (int k = 2; k <= 6; ++k) far.push_back(k), rest.push_back(0.5f * k), path_last.push_back(first_link + k - 1);
  world.add_long_range_attachments({5, anchor.data(), far.data(), rest.data(), path_first.data(), path_last.data()});
  CHECK(world.long_range_attachments().size() == 5);
  // The end hangs at the rope's length, the attachments holding it there.
  world.step(1.0f / 60.0f, 60);
  CHECK_NEAR(world.particles().position[2 * 6 + 1], -3.0f, 1e-3f);
  const std::int64_t cut = first_link + 3;  // between particles 3 and 4
  world.remove_distance_constraints(&cut, 1);
  // Left: links 0-2 and 4-5, attachments to particles 2 and 3.
  CHECK(world.distance_constraints().size() == 5);
  CHECK(world.long_range_attachments().size() == 2);
  CHECK(world.long_range_attachments().particle[0] == 2 && world.long_range_attachments().particle[1] == 3);
  // An attachment whose path names a missing id is refused, and nothing changes.
  const std::int64_t gone = cut, a0 = 0, b0 = 6;
  const float rest6 = 3.0f;
  bool threw = false;
  try {
    world.add_long_range_attachments({1, &a0, &b0, &rest6, &gone, &gone});
  } catch (const std::invalid_argument&) {
    threw = true;
  }
  CHECK(threw && world.long_range_attachments().size() == 2);
  // Removing a particle drops the attachments to it.
  const std::int64_t third = 3;
  world.remove_particles(&third, 1);
  CHECK(world.long_range_attachments().size() == 1);
}

// Excluding and including a pair again: it stops and starts colliding.
TEST(include_collisions_undoes_exclude_collisions) {
  WorldSettings s;
  s.gravity = {0, 0, 0};
  World<2> world(s);
  test::add<2>(world, {0, 0, 0.3f, 0}, 0.25f);
  const std::int64_t a = 0, b = 1;
  world.exclude_collisions(&a, &b, 1);
  CHECK(world.find_contacts(Broadphase::Grid).empty());
  world.include_collisions(&a, &b, 1);
  CHECK(world.excluded_pairs().empty());
  CHECK(world.find_contacts(Broadphase::Grid).size() == 1);
}
