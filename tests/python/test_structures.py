"""Constraint types, builders, filtering and events."""

import math
import warnings

import numpy as np
import pytest

import verletpp as vp
from verletpp import builders
from verletpp.rotation import rotation_matrix
from conftest import soft_overlap_after


def test_rope_never_exceeds_its_length_and_goes_slack():
    world = vp.World(dim=2, substeps=8)
    made = builders.rope(world, (0, 5), (3, 5), 12, 0.05)          # swings down from horizontal
    ball = world.add_particles((3.3, 5), radius=0.1)               # a ball, 4x a link, on the free end
    world.add_distance_constraints([[made["particles"][-1], ball[0]]], rope=True)
    peak = 0.0
    for _ in range(240):
        world.step(1 / 60)
        peak = max(peak, float(world.constraint_strains().max()))
    # A whip from horizontal at the default 8 substeps x 4 iterations: the Gauss-Seidel
    # residual keeps it within 2% of its length; a rope shorter than its length is slack.
    assert peak < 0.02
    slack = vp.World(dim=2, gravity=(0, 0))
    ends = slack.add_particles([[0, 0], [0.5, 0]], radius=0.05)
    slack.add_distance_constraints([ends], rest_length=1.0, rope=True)
    slack.step(1 / 60, 30)
    assert np.linalg.norm(slack.positions[1] - slack.positions[0]) == pytest.approx(0.5, abs=1e-6)


def test_spring_oscillates_at_sqrt_k_over_m():
    k, m = 40.0, 0.5
    world = vp.World(dim=2, gravity=(0, 0), substeps=32)
    ids = world.add_particles([[0, 0], [1.1, 0]], radius=0.01, mass=[1.0, m], kinematic=np.array([True, False]))
    world.add_springs([ids], stiffness=k, rest_length=1.0)
    dt, xs = 1 / 240, []
    for _ in range(240 * 5):
        world.step(dt)
        xs.append(float(world.positions[1, 0]) - 1.0)
    xs = np.array(xs)
    up = np.nonzero((xs[:-1] < 0) & (xs[1:] >= 0))[0]
    times = (up + -xs[up] / (xs[up + 1] - xs[up])) * dt
    assert np.diff(times).mean() == pytest.approx(2 * math.pi * math.sqrt(m / k), rel=0.02)


def test_damped_spring_loses_amplitude():
    world = vp.World(dim=2, gravity=(0, 0), substeps=16)
    ids = world.add_particles([[0, 0], [1.2, 0]], radius=0.01, kinematic=np.array([True, False]))
    world.add_springs([ids], stiffness=50.0, damping=2.0, rest_length=1.0)
    world.step(1 / 60, 180)
    assert abs(float(world.positions[1, 0]) - 1.0) < 0.01 * 0.2


def _bridge_world(ball_mass):
    world = vp.World(dim=2, substeps=8, iterations=4)
    made = builders.bridge(world, (-4, 0), (4, 0), 15, radius=0.1, mass=0.1, break_strain=0.02)
    if ball_mass:
        world.add_particles((0, 0.6), radius=0.3, mass=ball_mass)
    return world, made


def test_bridge_holds_its_own_weight_and_breaks_under_a_heavy_load():
    world, _ = _bridge_world(None)
    broken = 0
    for _ in range(300):
        world.step(1 / 60)
        broken += len(world.broken_constraints[0])
    assert broken == 0 and world.constraint_strains().max() < 0.02
    world, made = _bridge_world(200.0)
    events = []
    for _ in range(300):
        strains_before = dict(zip(world.distance_constraints["ids"], world.constraint_strains()))
        world.step(1 / 60)
        ids, strains = world.broken_constraints
        events += [(int(i), float(s), strains_before.get(int(i), 0.0)) for i, s in zip(ids, strains)]
    assert events, "a 200 kg ball must break the 2% bridge"
    first_id, first_strain, _ = events[0]
    assert first_strain > 0.02
    assert first_id in set(made["constraints"].tolist())
    assert len(world.distance_constraints["ids"]) == len(made["constraints"]) - len(events)


def test_cloth_pinned_at_two_corners_hangs_within_five_percent():
    world = vp.World(dim=3, substeps=8, iterations=8, damping=0.5)
    made = builders.cloth(world, (0, 3, 0), (2.0, 2.0), (12, 12))
    world.step(1 / 60, 300)
    strains = world.constraint_strains()[: len(made["structural"])]  # rows follow ids in a fresh world
    assert np.isfinite(world.positions).all()
    assert strains.max() < 0.05
    assert world.positions[:, 1].min() < 3.0 - 1.0   # it hangs down


def test_collision_filter_and_constraint_exclusion():
    world = vp.World(dim=2, gravity=(0, 0), substeps=1)
    ids = world.add_particles([[0, 0], [0.1, 0], [5, 0], [5.1, 0], [9, 0], [9.1, 0]], radius=0.2)
    world.set_collision_filter(ids[:2], group=[1, 2], mask=[1, 1])   # 0 ignores group 2
    world.add_distance_constraints([ids[2:4]], collide=False)         # joined, set not to collide
    assert world.find_contacts("grid").tolist() == [[4, 5]]
    assert world.find_contacts("brute_force").tolist() == [[4, 5]]
    world.step(1 / 60)
    x = world.positions
    assert np.linalg.norm(x[1] - x[0]) == pytest.approx(0.1, abs=1e-6)   # never pushed apart
    assert 0.4 - np.linalg.norm(x[5] - x[4]) == pytest.approx(soft_overlap_after(0.3, 1 / 60, 1), abs=1e-6)  # the free pair is


def test_pins_follow_moving_targets():
    world = vp.World(dim=2)
    ids = world.add_particles([[0, 0], [0, -0.5]], radius=0.05)
    world.add_distance_constraints([ids])
    pin = world.add_pins(ids[:1])
    for f in range(60):
        world.set_pin_targets(pin, [[f / 60, 0.0]])
        world.step(1 / 60)
    np.testing.assert_allclose(world.positions[0], [59 / 60, 0.0], atol=1e-4)
    world.remove_pins(pin)
    world.step(1 / 60, 10)
    assert world.positions[0, 1] < -0.01      # released, it falls


def test_contact_events_match_brute_force_and_callbacks_run_once_per_frame():
    world = vp.World(dim=2)
    rng = np.random.default_rng(3)
    world.add_particles(rng.uniform(-2, 2, (150, 2)) + [0, 2.5], radius=0.15)
    world.add_box((0, -0.5), (3, 0.5))
    calls, counts = [], []

    def on_frame(w):
        calls.append(1)
        ev = w.contact_events()
        brute = w.find_contacts("brute_force")
        np.testing.assert_array_equal(ev["pairs"], brute)
        x, r = w.positions.astype(np.float64), w.radii.astype(np.float64)
        a, b = w.rows(brute[:, 0]), w.rows(brute[:, 1])
        np.testing.assert_allclose(ev["depths"], r[a] + r[b] - np.linalg.norm(x[a] - x[b], axis=1), atol=1e-6)
        inside = w.collider_distance(x) < r
        assert len(ev["collider_pairs"]) == int(inside.sum())
        np.testing.assert_array_equal(ev["collider_pairs"][:, 0], w.ids[inside])
        counts.append(len(brute))

    world.on_frame(on_frame)
    world.step(1 / 60, 40)
    assert len(calls) == 40 and max(counts) > 0


def test_thread_count_invariance_with_every_constraint_type():
    hashes = []
    for threads in (1, 2):
        world = vp.World(dim=2, threads=threads, parallel_min_items=1)   # every parallel path runs
        rng = np.random.default_rng(1)
        world.add_particles(rng.uniform(-8, 8, (5000, 2)) + [0, 10], radius=0.08, material=world.add_material(0.3, 0.2))
        builders.rope(world, (-6, 20), (-2, 20), 20, 0.05)
        builders.chain(world, (2, 20), (6, 20), 20, 0.05)
        builders.bridge(world, (-6, 5), (6, 5), 30, break_strain=0.02)
        builders.cloth(world, (-3, 25), (3, 2), (10, 5))
        springs = world.add_particles([[0, 30], [0.6, 30]], radius=0.05)
        world.add_springs([springs], stiffness=100.0, damping=1.0)
        world.add_pins(springs[:1])
        builders.rope(world, (-6, 28), (-2, 28), 20, 0.05, bending_compliance=1e-3, long_range=True, group="cable")
        builders.soft_blob(world, (4, 32), 0.6, 24)
        builders.tank(world, (-4, 34))
        builders.box_of_spheres(world, (0, 36), (0.8, 0.8), 0.1, stiffness=0.7)
        limited = world.add_particles([[8, 30], [8.5, 30], [9, 30]], radius=0.05, kinematic=[True, False, False])
        world.add_distance_constraints([limited[:2], limited[1:]])
        world.add_angle_constraints([limited], min_angle=2.5, max_angle=3.5)
        builders.rope(world, (-10, 45), (10, 45), 400, 0.02, pinned=(True, True), bending_compliance=1e-2,
                      group="long")
        world.add_half_plane((0, 0), (0, 1))
        world.step(1 / 60, 100)
        hashes.append(world.state_hash())
    assert hashes[0] == hashes[1]
    assert world.stats["constraints"] > 1200


# ------------------------------------------------------------------ angle constraints
def _arm(dim, compliance=0.0, angle=None, **limits):
    """Two kinematic particles (-1, 0) and (0, 0) and a free one at (1, 0) on a rigid link:
    the angle at the origin starts straight (pi)."""
    world = vp.World(dim=dim, substeps=16, iterations=8)
    zero = [0.0] * (dim - 2)
    ids = world.add_particles([[-1, 0] + zero, [0, 0] + zero, [1, 0] + zero], radius=0.05, mass=1.0,
                              kinematic=[True, True, False])
    world.add_distance_constraints([[ids[1], ids[2]]])
    if angle is not None or limits:
        world.add_angle_constraints([ids], angle, compliance=compliance, **limits)
    return world, ids


def _angle_at_origin(world):
    x = world.positions.astype(np.float64)
    u, v = x[0] - x[1], x[2] - x[1]
    if world.dim == 2:
        return math.atan2(u[0] * v[1] - u[1] * v[0], u @ v)
    return math.atan2(np.linalg.norm(np.cross(u, v)), u @ v)


@pytest.mark.parametrize("dim", [2, 3])
def test_a_compliant_angle_bends_as_the_closed_form_says(dim):
    # A horizontal arm of length L = 1 and mass m = 1 under gravity: the angle constraint
    # carries the torque m g L, so it bends by alpha m g L (alpha = compliance, rad/(N m)).
    alpha = 2e-3
    world, _ = _arm(dim, compliance=alpha, angle=math.pi)
    if dim == 3:                 # straight in 3D has no bending plane yet: start slightly bent
        world.positions[2, 1] = -1e-3
    world.set_settings(damping=5.0)
    world.step(1 / 60, 240)
    bend = math.pi - abs(_angle_at_origin(world))
    assert bend == pytest.approx(alpha * 1.0 * 9.81 * 1.0, rel=0.05)
    assert world.positions[2, 1] < 0


def test_a_rigid_angle_holds_and_a_limited_one_is_free_inside_its_range():
    held, _ = _arm(2, angle=math.pi)
    held.step(1 / 60, 120)
    assert abs(_angle_at_origin(held)) == pytest.approx(math.pi, abs=1e-3)   # straight, against gravity

    # Limits pi +- 0.5 (a 2D range through pi): the arm falls freely until it has turned 0.5
    # rad; the angle from arm a (-x) counter-clockwise to the falling arm is then pi - 0.5.
    limited, _ = _arm(2, min_angle=math.pi - 0.5, max_angle=math.pi + 0.5)
    free, _ = _arm(2, angle=None)
    for _ in range(3):
        limited.step(1 / 60)
        free.step(1 / 60)
    np.testing.assert_array_equal(limited.positions, free.positions)   # inside the range: untouched
    limited.set_settings(damping=5.0)
    limited.step(1 / 60, 240)
    assert _angle_at_origin(limited) == pytest.approx(math.pi - 0.5, abs=0.01)


def test_rope_bending_keeps_a_cantilever_nearly_straight():
    world = vp.World(dim=2, substeps=16, iterations=8)
    stiff = builders.rope(world, (0, 0), (2, 0), 10, 0.05, rigid=True, bending_compliance=1e-6,
                          pinned=(True, False), group="stiff")
    loose = builders.rope(world, (0, 3), (2, 3), 10, 0.05, rigid=True, pinned=(True, False), group="loose")
    # A cantilever needs its first joint held too: pin the second particle of each.
    world.add_pins([stiff["particles"][1], loose["particles"][1]])
    world.step(1 / 60, 120)
    x = world.positions
    assert x[world.rows(stiff["particles"][-1:])[0], 1] > -0.05          # droops less than 5 cm
    assert x[world.rows(loose["particles"][-1:])[0], 1] < 3 - 1.0        # a plain chain hangs down
    assert len(stiff["bending"]) == 9 and len(loose["bending"]) == 0


# -------------------------------------------------------------------- shape matching
def _shape_error(world, group):
    """Largest relative change of any pairwise distance inside a group (0 = rest shape)."""
    g = world.shape_groups
    x = world.positions[world.rows(g["members"][group])].astype(np.float64)
    q = g["rest_offsets"][group].astype(np.float64)
    a, b = np.triu_indices(len(x), 1)
    now, rest = np.linalg.norm(x[a] - x[b], axis=1), np.linalg.norm(q[a] - q[b], axis=1)
    return float(np.max(np.abs(now - rest) / rest))


@pytest.mark.parametrize("dim", [2, 3])
def test_a_box_of_spheres_dropped_on_a_corner_tips_over_and_rests_on_a_face(dim):
    world = vp.World(dim=dim)
    grip = world.add_material(friction=0.5)
    world.add_box([0, -1, 0][:dim], [20, 1, 20][:dim], material=grip)
    box = builders.box_of_spheres(world, [0, 3, 0][:dim], [1.0] * dim, 0.1, material=grip)
    rows = world.rows(box["particles"])
    # Turn it 55 degrees about z so that it lands on an edge (a corner in 2D).
    x = world.positions
    turn = np.eye(dim)
    turn[:2, :2] = rotation_matrix(math.radians(55), 2)
    center = x[rows].mean(axis=0)
    x[rows] = (x[rows] - center) @ turn.T + center
    turned = 0.0
    for _ in range(480):
        world.step(1 / 60)
        turned = max(turned, abs(rotation_matrix(world.shape_groups["rotations"][0], dim)[0, 1]))
    g = world.shape_groups
    r = rotation_matrix(g["rotations"][0], dim)
    # At rest on a face: one of the box's axes (columns of R) is vertical within 1 degree.
    assert np.max(np.abs(r[1])) > math.cos(math.radians(1))
    assert np.min(np.abs(r[1])) < 0.02
    assert g["centers"][0][1] == pytest.approx(0.5, abs=0.01)           # half its height above the floor
    assert np.abs(world.velocities).max() < 0.01
    assert _shape_error(world, 0) < 0.01                                   # rest shape within 1%
    assert turned > math.sin(math.radians(60))                             # it did tip over on the way


@pytest.mark.parametrize("dim", [2, 3])
def test_two_rigid_boxes_stack(dim):
    world = vp.World(dim=dim)
    grip = world.add_material(friction=0.5)
    world.add_box([0, -1, 0][:dim], [20, 1, 20][:dim], material=grip)
    builders.box_of_spheres(world, [0, 0.55, 0][:dim], [1.0] * dim, 0.1, material=grip)
    builders.box_of_spheres(world, [0.15, 1.8, 0][:dim], [1.0] * dim, 0.1, material=grip)
    world.step(1 / 60, 360)
    centers = world.shape_groups["centers"]
    # The top box nests into the bumps of the bottom one by at most a sphere radius.
    assert centers[0][1] == pytest.approx(0.5, abs=0.01)
    assert 1.4 < centers[1][1] < 1.51
    assert abs(centers[1][0] - centers[0][0]) < 0.3
    assert np.abs(world.velocities).max() < 0.01
    assert max(_shape_error(world, 0), _shape_error(world, 1)) < 0.01


def test_shape_fit_recovers_a_rigid_motion_exactly():
    world = vp.World(dim=3, gravity=(0, 0, 0))
    rng = np.random.default_rng(5)
    ids = world.add_particles(rng.uniform(-1, 1, (20, 3)), radius=0.01, mass=rng.uniform(0.5, 2, 20))
    world.add_shape_group(ids, stiffness=0.0)             # stiffness 0: the fit only watches
    axis = np.array([1.0, 2.0, -0.5]) / np.linalg.norm([1.0, 2.0, -0.5])
    angle = 2.0
    q = np.concatenate([axis * math.sin(angle / 2), [math.cos(angle / 2)]])
    rest = world.shape_groups["rest_offsets"][0].astype(np.float64)
    world.positions[:] = rest @ rotation_matrix(q, 3).T + [5.0, -2.0, 1.0]
    world.step(1 / 60)
    g = world.shape_groups
    np.testing.assert_allclose(g["centers"][0], [5.0, -2.0, 1.0], atol=1e-5)
    np.testing.assert_allclose(rotation_matrix(g["rotations"][0], 3), rotation_matrix(q, 3), atol=1e-5)


def test_a_tank_falls_straight_and_rests_level_without_creeping():
    world = vp.World(dim=2)
    grip = world.add_material(friction=0.8)
    world.add_box((0, -1), (20, 1), material=grip)
    made = builders.tank(world, (0, 0.5), material=grip)
    start = world.shape_groups["centers"][0].copy()
    world.step(1 / 60, 15)
    falling = world.shape_groups["centers"][0].copy()          # just before it lands (frame 18)
    world.step(1 / 60, 45)
    landed = world.shape_groups["centers"][0].copy()
    world.step(1 / 60, 240)
    g = world.shape_groups
    assert abs(falling[0] - start[0]) < 1e-4                     # free fall: no sideways drift at all
    assert abs(g["centers"][0][0] - landed[0]) < 1e-4           # at rest: no creep
    assert abs(landed[0] - start[0]) < 0.02                     # the landing itself shifts it ~1 cm
    assert abs(g["rotations"][0]) < 0.01
    assert world.positions[world.rows(made["particles"])][:, 1].min() == pytest.approx(0.1, abs=0.005)


# ------------------------------------------------------------------------ soft blobs
@pytest.mark.parametrize("dim,n", [(2, 32), (3, 162)])
def test_a_soft_blob_keeps_its_area_or_volume_on_a_floor(dim, n):
    world = vp.World(dim=dim)
    world.add_box([0, -1, 0][:dim], [20, 1, 20][:dim], material=world.add_material(friction=0.3))
    blob = builders.soft_blob(world, [0, 2, 0][:dim], 0.5, n)
    rest = world.volume_constraints["rest_volume"][0]
    exact = math.pi * 0.25 if dim == 2 else 4 / 3 * math.pi * 0.125
    assert rest == pytest.approx(exact, rel=0.05)                     # the skin is a fine polygon / mesh
    worst = 0.0
    for _ in range(300):
        world.step(1 / 60)
        worst = max(worst, abs(world.enclosed_volumes()[0] / rest - 1))
    assert worst < 0.05
    x = world.positions[world.rows(blob["particles"])]
    assert x[:, 1].min() > 0.0 and x[:, 1].max() < 1.2                 # landed and resting on the floor
    inflated = vp.World(dim=dim, gravity=[0.0] * dim)
    builders.soft_blob(inflated, [0.0] * dim, 0.5, n, pressure=1.2)
    inflated.step(1 / 60, 120)
    assert inflated.enclosed_volumes()[0] / inflated.volume_constraints["rest_volume"][0] > 1.1


# ------------------------------------------------------------------- contact events
def test_contacts_begin_and_end_once():
    world = vp.World(dim=2, gravity=(0, 0))
    ids = world.add_particles([[0, 0], [1, 0]], radius=0.25)
    world.add_half_plane((0, -1), (0, 1))
    ev = world.contact_events()
    assert len(ev["pairs"]) == 0 and len(ev["began"]) == 0
    world.positions[1] = (0.4, 0)                       # now they overlap
    ev = world.contact_events()
    np.testing.assert_array_equal(ev["began"], [ids])
    np.testing.assert_allclose(ev["normals"], [[-1, 0]], atol=1e-6)
    assert ev["depths"][0] == pytest.approx(0.1, abs=1e-6)
    np.testing.assert_allclose(ev["points"], [[0.2, 0]], atol=1e-6)
    assert len(world.contact_events()["began"]) == 0   # still touching: nothing new
    world.positions[1] = (2, 0)
    ev = world.contact_events()
    np.testing.assert_array_equal(ev["ended"], [ids])
    assert len(ev["pairs"]) == 0
    world.positions[0] = (0, -0.9)                      # into the floor
    ev = world.contact_events()
    np.testing.assert_array_equal(ev["collider_began"], [[ids[0], 0]])
    np.testing.assert_allclose(ev["collider_points"], [[0, -1]], atol=1e-6)
    np.testing.assert_allclose(ev["collider_normals"], [[0, 1]], atol=1e-6)
    assert ev["collider_depths"][0] == pytest.approx(0.15, abs=1e-6)


def test_the_engine_records_events_every_frame_when_asked():
    world = vp.World(dim=2, contact_events=True)
    rng = np.random.default_rng(9)
    world.add_particles(rng.uniform(-2, 2, (200, 2)) + [0, 2], radius=0.15)
    world.add_box((0, -0.5), (3, 0.5))
    touching: set = set()
    for _ in range(60):
        world.step(1 / 60)
        ev = world._core.contact_events()               # what the engine stored, not recomputed
        pairs = {tuple(p) for p in ev["pairs"]}
        assert pairs == {tuple(p) for p in world.find_contacts("brute_force")}
        assert {tuple(p) for p in ev["began"]} == pairs - touching
        assert {tuple(p) for p in ev["ended"]} == touching - pairs
        touching = pairs
    assert touching


def test_the_most_loaded_link_breaks_first_at_the_closed_form_load():
    # A vertical chain: anchor, four 1 kg links, a 10 kg ball; compliant links of length
    # L = 0.2 stretch by compliance * tension, and the top link carries 14 kg. Gravity
    # ramps up slowly (quasi-static), so the top link must break when
    # compliance * 14 kg * g / L reaches break_strain, and no other link may break first.
    L, compliance, limit = 0.2, 4e-5, 0.03
    world = vp.World(dim=2, gravity=(0, 0), substeps=16, iterations=8)
    ids = world.add_particles([[0, -L * k] for k in range(6)], radius=0.02, mass=[1, 1, 1, 1, 1, 10],
                              kinematic=[True] + [False] * 5)
    links = world.add_distance_constraints(np.column_stack([ids[:-1], ids[1:]]), compliance=compliance,
                                           break_strain=limit, damping=30.0)
    g_break = limit * L / (compliance * 14)            # 10.7 m/s^2
    for frame in range(1, 600):
        g = 12.0 * frame / 600
        world.set_settings(gravity=(0, -g))
        world.step(1 / 60)
        broken, strains = world.broken_constraints
        if len(broken):
            break
    assert broken.tolist() == [links[0]]
    assert strains[0] == pytest.approx(limit, rel=0.05)
    assert g == pytest.approx(g_break, rel=0.03)


@pytest.mark.parametrize("dim", [2, 3])
def test_a_free_rigid_body_keeps_its_momentum(dim):
    # No gravity, a spin and a push: shape matching must not add momentum of its own
    # (float rounding once made resting bodies drift at 1 cm/s).
    world = vp.World(dim=dim, gravity=[0.0] * dim)
    made = builders.tank(world, [0.0] * dim)
    rows = world.rows(made["particles"])
    x = world.positions[rows].astype(np.float64)
    center = x.mean(axis=0)
    spin = np.zeros_like(x)
    spin[:, 0], spin[:, 1] = -(x[:, 1] - center[1]), x[:, 0] - center[0]      # 1 rad/s about z
    push = np.zeros(dim)
    push[0] = 0.5
    world.set_velocities(spin + push)
    world.step(1 / 60, 120)
    m = world.masses[rows][:, None]
    momentum = (m * world.velocities[rows]).sum(axis=0) / m.sum()
    np.testing.assert_allclose(momentum, push, atol=1e-4)
    np.testing.assert_allclose(world.shape_groups["centers"][0], center + push * 2.0, atol=1e-3)


def _touching_by_brute_force(x, r, ids):
    """The reference: id pairs of a group whose spheres lie within 10% of their radii, all pairs tried."""
    x, r = x.astype(np.float64), r.astype(np.float64)
    i, j = np.triu_indices(len(ids), 1)
    near = np.linalg.norm(x[i] - x[j], axis=1) <= 1.1 * (r[i] + r[j])
    return sorted(map(tuple, np.sort(np.stack([ids[i[near]], ids[j[near]]], axis=1), axis=1).tolist()))


@pytest.mark.parametrize("dim", [2, 3])
def test_a_shape_group_owns_its_exclusions_and_releasing_it_frees_only_them(dim):
    world = vp.World(dim=dim)
    rng = np.random.default_rng(4)
    # A loose heap of mixed spheres (some touch, some nearly, most not), and two bystanders.
    x = rng.uniform(0, 1.2, (150, dim))
    r = rng.uniform(0.05, 0.12, 150)
    body = world.add_particles(x, radius=r)
    loose = world.add_particles(np.full((2, dim), 5.0) + np.eye(2, dim) * 0.3, radius=0.1)
    expected = _touching_by_brute_force(x.astype(np.float32), r.astype(np.float32), body)
    assert len(expected) > 50
    # The user's exclusions: a pair of touching members (the group excludes it too) and the bystanders.
    mine = [list(expected[0]), [int(loose[0]), int(loose[1])]]
    world.exclude_collisions(mine)
    group = world.add_shape_group(body, 1.0)
    union = sorted(set(expected) | {tuple(sorted(p)) for p in mine})
    assert sorted(map(tuple, world.excluded_pairs.tolist())) == union
    assert sorted(map(tuple, world.user_excluded_pairs.tolist())) == sorted(map(tuple, mine))
    assert not world.shape_groups["collide_within"][0]
    # include_collisions undoes the user's own only: the group keeps its pairs.
    world.include_collisions([mine[1]])
    assert tuple(mine[1]) not in set(map(tuple, world.excluded_pairs.tolist()))
    world.exclude_collisions([mine[1]])
    world.remove_constraints("shape", [group])
    assert sorted(map(tuple, world.excluded_pairs.tolist())) == sorted(map(tuple, mine))
    # collide_within=True excludes nothing.
    world.add_shape_group(body, 1.0, collide_within=True)
    assert world.shape_groups["collide_within"][0]
    assert sorted(map(tuple, world.excluded_pairs.tolist())) == sorted(map(tuple, mine))


def test_cutting_a_rope_and_releasing_a_body():
    world = vp.World(dim=2)
    world.add_box((0, -1), (20, 1))
    hanging = builders.rope(world, (0, 6), (0, 3), 10, 0.05, rigid=True, bending_compliance=1e-2, long_range=True)
    ball = world.add_particles((0, 2.8), radius=0.2)
    world.add_distance_constraints([[hanging["particles"][-1], ball[0]]])
    blob = builders.soft_blob(world, (4, 2), 0.5, 16)
    crate = builders.box_of_spheres(world, (-4, 2), (0.6, 0.6), 0.1)
    world.step(1 / 60, 30)
    cut = hanging["constraints"][5]
    counts = world.constraint_counts
    builders.cut(world, hanging, 5)     # the link, the 5 attachments reaching past it, 2 bends
    world.remove_constraints("volume", [blob["volume"]])
    world.remove_constraints("shape", [crate["shape"]])
    assert world.constraint_counts == {**counts, "distance": counts["distance"] - 1, "angle": counts["angle"] - 2,
                                       "long_range": counts["long_range"] - 5, "volume": 0, "shape": 0}
    with pytest.raises(ValueError, match="already cut"):
        builders.cut(world, hanging, 5)
    assert cut not in world.distance_constraints["ids"]
    world.step(1 / 60, 60)
    x = world.positions
    assert x[world.rows(ball)[0], 1] < 0.5                        # the cut end fell to the floor
    assert x[world.rows(hanging["particles"][:5]), 1].min() > 4.0  # the top half still hangs
    # The released crate is loose spheres again: they collide with each other, none inside another.
    spheres = x[world.rows(crate["particles"])].astype(np.float64)
    a, b = np.triu_indices(len(spheres), 1)
    assert np.linalg.norm(spheres[a] - spheres[b], axis=1).min() > 0.9 * 0.2
    assert len(world.excluded_pairs) == 0 or not np.isin(world.excluded_pairs, crate["particles"]).any()
    before = world.constraint_counts
    with pytest.raises(IndexError, match="ids"):
        world.remove_constraints("distance", [hanging["constraints"][0], cut])   # cut is gone already
    assert world.constraint_counts == before
    with pytest.raises(ValueError, match="kind"):
        world.remove_constraints("springs", [0])


def test_long_range_attachments_keep_a_rope_from_stretching_under_a_heavy_load():
    # A 5 kg ball on a rope of 8 g links (600:1) swinging down from horizontal: at the
    # defaults (10 x 3) the links alone stretch 14% at the bottom of the swing; with the
    # anchor tethered to every particle (the builder's default) the rope stays within 1%.
    peaks = {}
    for long_range in (False, True):
        world = vp.World(dim=2)
        made = builders.rope(world, (0, 5), (3, 5), 10, 0.05, long_range=long_range)
        ball = world.add_particles((3.3, 5), radius=0.2, mass=5.0)
        world.add_distance_constraints([[made["particles"][-1], ball[0]]], rope=True)
        links = np.isin(world.distance_constraints["ids"], made["constraints"])
        peaks[long_range] = 0.0
        for _ in range(240):
            world.step(1 / 60)
            peaks[long_range] = max(peaks[long_range], float(world.constraint_strains()[links].max()))
        assert len(made["long_range"]) == (9 if long_range else 0)
    assert peaks[False] > 0.05 and peaks[True] < 0.01


@pytest.mark.parametrize("how", ["link", "particle"])
def test_a_rope_cut_by_hand_falls_its_attachments_go_with_the_link(how):
    world = vp.World(dim=2)
    world.add_box((0, -1), (20, 1))
    made = builders.rope(world, (0, 6), (0, 3), 10, 0.05, long_range=True)      # hangs from its top
    world.step(1 / 60, 30)
    attachments = len(made["long_range"])
    if how == "link":
        world.remove_constraints("distance", [made["constraints"][4]])        # between particles 4 and 5
    else:
        world.remove_particles([made["particles"][5]])
    left = np.isin(world.long_range_attachments["ids"], made["long_range"]).sum()
    assert left == 3 == attachments - 6     # only those to particles 2..4 span no removed link
    world.step(1 / 60, 90)
    tail = world.positions[world.rows(made["particles"][-1:])[0]]
    assert tail[1] < 0.2                                                          # the loose end fell


def test_a_rope_with_attachments_round_trips_and_still_cuts(tmp_path):
    world = vp.World(dim=2)
    builders.rope(world, (0, 6), (3, 6), 8, 0.05, long_range=True, pinned=(True, True))
    world.step(1 / 60, 20)
    again = vp.load_scene(vp.save_scene(world, tmp_path / "rope.json"))
    np.testing.assert_array_equal(again.long_range_attachments["pairs"] - again.ids[0],
                                  world.long_range_attachments["pairs"] - world.ids[0])
    np.testing.assert_array_equal(again.long_range_attachments["path"] - again.distance_constraints["ids"][0],
                                  world.long_range_attachments["path"] - world.distance_constraints["ids"][0])
    world.step(1 / 60, 20)
    again.step(1 / 60, 20)
    assert again.state_hash() == world.state_hash()
    before = again.constraint_counts
    again.remove_constraints("distance", [again.distance_constraints["ids"][3]])   # a link in the middle
    # Of 2 x 6 attachments (both ends pinned, none to the other end): each anchor loses those
    # reaching past link 3, i.e. 4 from the start side (to particles 4..7) and 3 from the end side.
    assert again.constraint_counts == {**before, "distance": before["distance"] - 1,
                                       "long_range": before["long_range"] - 4 - 3}


def test_an_events_callback_gets_every_frames_contacts_and_breaks():
    world = vp.World(dim=2)
    world.add_box((0, -0.5), (4, 0.5))
    rng = np.random.default_rng(4)
    world.add_particles(rng.uniform(-2, 2, (120, 2)) + [0, 2.5], radius=0.15)
    pair = world.add_particles([[3.0, 4.0], [3.5, 4.0]], radius=0.05, kinematic=True,
                               velocities=[[0.0, 0.0], [2.0, 0.0]])   # pulled apart: it breaks at once
    link = world.add_distance_constraints([pair], break_strain=0.01)
    frames = []

    def check(events):
        frames.append(len(events["pairs"]))
        np.testing.assert_array_equal(events["pairs"], world.find_contacts("brute_force"))
        if len(frames) == 1:
            np.testing.assert_array_equal(events["broken_ids"], link)
            assert events["broken_strains"][0] > 0.01
        else:
            assert len(events["broken_ids"]) == 0

    world.on_events(check)
    assert world.settings["contact_events"]
    world.step(1 / 60, 30)
    assert len(frames) == 30 and max(frames) > 0


def test_a_straight_3d_joint_told_to_bend_does_bend():
    # At exactly 180 degrees the bending plane is undefined; a fixed perpendicular picks one.
    world = vp.World(dim=3, gravity=(0, 0, 0), damping=5.0)
    ids = world.add_particles([[-1, 0, 0], [0, 0, 0], [1, 0, 0]], radius=0.05, kinematic=[True, True, False])
    world.add_distance_constraints([ids[1:]])
    world.add_angle_constraints([ids], angle=math.pi / 2)
    world.step(1 / 60, 60)
    x = world.positions.astype(np.float64)
    u, v = x[0] - x[1], x[2] - x[1]
    assert math.atan2(np.linalg.norm(np.cross(u, v)), u @ v) == pytest.approx(math.pi / 2, abs=1e-3)
    assert np.linalg.norm(v) == pytest.approx(1.0, abs=1e-4)


# Sites per spacing^dim of each lattice: hexagonal 2 / sqrt(3), face-centred cubic sqrt(2).
LATTICE_DENSITY = {(2, "hex"): 2 / math.sqrt(3), (2, "square"): 1.0, (3, "hex"): math.sqrt(2), (3, "square"): 1.0}


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("lattice", ["hex", "square"])
def test_fill_packs_a_ball_without_overlaps_at_the_lattice_density(dim, lattice):
    world = vp.World(dim=dim)
    radius, size, center = (0.03, 1.5, [1.0, 2.0]) if dim == 2 else (0.06, 1.2, [1.0, 2.0, 3.0])
    ids = builders.fill(world, (center, size), radius, lattice=lattice)
    reach = size - radius                   # how far from the centre a particle's centre may be
    volume = math.pi * reach**2 if dim == 2 else 4 / 3 * math.pi * reach**3
    assert len(ids) == pytest.approx(volume * LATTICE_DENSITY[dim, lattice] / (2.02 * radius) ** dim, rel=0.03)
    assert len(world.find_contacts()) == 0
    assert np.linalg.norm(world.positions - np.array(center), axis=1).max() <= reach + 1e-5
    assert world.groups["fill"].tolist() == ids.tolist()
    with warnings.catch_warnings():
        warnings.simplefilter("error", vp.OverlapWarning)
        world.step()


def test_fill_keeps_clear_of_colliders_so_a_bin_fills_inside_its_walls():
    world = vp.World(dim=2)
    world.add_box((0, -0.5), (3, 0.5))
    world.add_box((-2.5, 2), (0.5, 2))
    world.add_box((2.5, 2), (0.5, 2))
    ids = builders.fill(world, ((-3, 0), (3, 2)), 0.05, lattice="square")
    x = world.positions
    assert world.collider_distance(x).min() >= 0.05 * (1 - 1e-3)
    assert x[:, 0].min() > -2 and x[:, 0].max() < 2 and x[:, 1].max() <= 2 - 0.05 + 1e-6
    per_axis = np.floor(np.array([4 - 0.1, 2 - 0.1]) / 0.101) + 1      # the square lattice of the free 4 x 2
    assert len(ids) == int(np.prod(per_axis))
    with warnings.catch_warnings():
        warnings.simplefilter("error", vp.OverlapWarning)
        world.step(1 / 60, 30)
    assert np.abs(world.positions[:, 0]).max() < 2         # and stays in the bin


def test_fill_takes_any_signed_distance_and_jitter_keeps_the_gaps_reproducibly():
    def shell(p):
        return np.abs(np.linalg.norm(p, axis=1) - 0.5) - 0.15

    def jittered(seed):
        world = vp.World(dim=3, gravity=(0, 0, 0))
        builders.fill(world, shell, 0.04, bounds=([-0.7] * 3, [0.7] * 3), spacing=0.1, jitter=1.0, seed=seed)
        return world

    world = jittered(7)
    x = world.positions.astype(np.float64)
    assert len(x) > 300 and shell(x).max() <= -0.04 + 1e-5
    assert len(world.find_contacts()) == 0
    gaps = np.linalg.norm(x[:, None] - x[None], axis=2)[np.triu_indices(len(x), 1)]
    assert gaps.min() >= 0.08 - 1e-5 and gaps.min() < 0.099    # moved off the lattice, still apart
    np.testing.assert_array_equal(jittered(7).positions, x.astype(np.float32))
    assert not np.array_equal(jittered(8).positions, world.positions)


def test_fill_passes_particle_options_and_an_empty_region_adds_nothing():
    world = vp.World(dim=2)
    heavy = world.add_material(friction=0.3)
    ids = builders.fill(world, ((0, 0), (1, 1)), 0.1, mass=2.0, material=heavy, velocities=(1.0, 0.0), group=None)
    assert np.all(world.masses[world.rows(ids)] == 2.0) and np.all(world.particle_materials == heavy)
    np.testing.assert_allclose(world.velocities, np.tile([1.0, 0.0], (len(ids), 1)), atol=1e-6)
    assert "fill" not in world.groups
    world.add_box((0, 0), (5, 5))
    assert len(builders.fill(world, ((0, 0), (1, 1)), 0.1)) == 0    # all inside the solid box


def test_builders_return_the_keys_their_typed_dicts_name():
    world = vp.World(dim=2)
    made = [(builders.RopeParts, builders.rope(world, (0, 5), (2, 5), 4, 0.05)),
            (builders.RopeParts, builders.chain(world, (0, 7), (2, 7), 4, 0.05)),
            (builders.BridgeParts, builders.bridge(world, (-6, 0), (-2, 0), 6)),
            (builders.ClothParts, builders.cloth(world, (4, 10), (1, 1), (4, 4))),
            (builders.BlobParts, builders.soft_blob(world, (8, 4), 0.5)),
            (builders.BodyParts, builders.box_of_spheres(world, (12, 2), (0.4, 0.4), 0.1)),
            (builders.BodyParts, builders.tank(world, (16, 1)))]
    for parts, value in made:
        assert set(value) == set(parts.__annotations__), parts.__name__


def _momenta(world):
    """Linear momentum and angular momentum about the centre of mass (3 components), float64."""
    x, v, m = world.positions.astype(np.float64), world.velocities.astype(np.float64), world.masses
    r = x - (m[:, None] * x).sum(0) / m.sum()
    lift = (lambda a: np.c_[a, np.zeros(len(a))]) if world.dim == 2 else (lambda a: a)
    return (m[:, None] * v).sum(0), (m[:, None] * np.cross(lift(r), lift(v))).sum(0)


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("omega", [2.0, 5.0])
def test_a_free_spinning_rigid_body_keeps_its_angular_momentum(dim, omega):
    """No gravity, 300 frames: shape matching is internal, so |dL| / |L| stays under 0.1%
    (the projections along the chord used to take cos(omega h) of the spin each substep:
    3.8% at 2 rad/s in 2D), and linear momentum stays at rounding level."""
    world = vp.World(dim=dim, gravity=(0.0,) * dim)
    builders.box_of_spheres(world, (0.0,) * dim, (1.0, 0.6, 0.4)[:dim], 0.1)
    r = world.positions.astype(np.float64) - world.positions.astype(np.float64).mean(0)
    axis = np.array([0.0, 0.0, 1.0]) if dim == 2 else np.array([0.3, 0.2, 1.0]) / np.linalg.norm([0.3, 0.2, 1.0])
    spin = np.cross(omega * axis, np.c_[r, np.zeros(len(r))] if dim == 2 else r)[:, :dim]
    world.set_velocities(spin)
    p0, l0 = _momenta(world)
    world.step(1 / 60, 300)
    p1, l1 = _momenta(world)
    assert np.linalg.norm(l1 - l0) / np.linalg.norm(l0) < 1e-3
    assert np.linalg.norm(p1 - p0) < 1e-5 * world.masses.sum() * omega


@pytest.mark.parametrize("dim", [2, 3])
def test_a_heavy_load_tied_to_a_rope_stretches_neither(dim):
    """A 20 kg ball on a rope of 8 g (2D) / 0.5 g (3D) links, 2,500:1 and 38,000:1, at the
    defaults (10 x 3): the tie stays within 1% (0.6% measured), the links within 2% while it
    swings (1.4%) and 1% at rest (0.7%); cutting the rope lets the ball fall."""
    world = vp.World(dim=dim)
    rope = builders.rope(world, start=(-4, 8, 0)[:dim], end=(0, 8, 0)[:dim], segments=20, radius=0.05)
    ball = world.add_particles((0.3, 8, 0)[:dim], radius=0.25, mass=20.0)
    made = builders.tie(world, rope, ball)
    assert world.masses[world.rows(ball)][0] / world.masses[world.rows(rope["particles"][1:2])][0] > 1000
    peak_link = peak_tie = 0.0
    for _ in range(240):
        world.step(1 / 60)
        strain, ids = world.constraint_strains(), world.distance_constraints["ids"]
        links, tie = strain[np.isin(ids, rope["constraints"])], strain[np.isin(ids, made["ties"])]
        peak_link, peak_tie = max(peak_link, links.max()), max(peak_tie, tie.max())
    assert peak_tie < 0.01 and peak_link < 0.02 and links.max() < 0.01
    builders.cut(world, rope, 10)
    assert not np.isin(made["long_range"], world.long_range_attachments["ids"]).any()
    vy = world.velocities[world.rows(ball)[0], 1]
    world.step(1 / 60, 30)         # held by nothing but its half of the rope (1% of its mass): it falls
    assert world.velocities[world.rows(ball)[0], 1] - vy == pytest.approx(-9.81 * 0.5, rel=0.05)


def test_tie_needs_a_rope_pinned_at_one_end():
    world = vp.World(dim=2)
    rope = builders.rope(world, (0, 0), (2, 0), 4, 0.05, pinned=(True, True))
    ball = world.add_particles((3, 0), radius=0.2)
    with pytest.raises(ValueError, match="pinned at exactly one end"):
        builders.tie(world, rope, ball)
