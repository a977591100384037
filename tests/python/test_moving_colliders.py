"""Kinematic colliders: platforms, paddles and drums that move while particles touch them.

Closed forms: with friction 1 a particle resting on a platform that moves at v moves at v
(no slip: within 1% over a second once it has caught up); on a drum turning at w it rises
with the wall at w while the wall is below its slip angle; a target pose is reached exactly.
"""

import pickle

import numpy as np
import pytest

import verletpp as vp
from verletpp import geometry
from verletpp.scene_library import drum_scene
from verletpp.scenes import read_scene, save_scene


def platform_world(dim=2, sleep=True):
    world = vp.World(dim=dim, sleep=sleep)
    grip = world.add_material(friction=1.0, restitution=0.0)
    half = [1.0, 0.1] + [1.0] * (dim - 2)
    platform = world.add_box([0.0] * dim, half, material=grip)
    ids = world.add_particles([[0.0, 0.2] + [0.0] * (dim - 2)], radius=0.1, material=grip)
    world.step(1 / 60, 30)
    return world, platform, ids


@pytest.mark.parametrize("dim", [2, 3])
def test_friction_carries_a_particle_on_a_moving_platform_without_slip(dim):
    world, platform, _ = platform_world(dim)
    velocity = [0.8, 0.0] + [0.3] * (dim - 2)
    world.set_collider_velocity(platform, velocity)
    world.step(1 / 60, 15)                                   # it catches up
    start, platform_start = world.positions[0].copy(), np.array(world.collider_motion(platform)["position"])
    world.step(1 / 60, 60)
    moved = world.positions[0] - start
    platform_moved = np.array(world.collider_motion(platform)["position"]) - platform_start
    np.testing.assert_allclose(platform_moved, np.array(velocity), rtol=1e-4, atol=1e-5)   # 1 s at v
    np.testing.assert_allclose(moved, platform_moved, rtol=0.01, atol=1e-3)
    assert abs(world.positions[0][1] - 0.2) < 0.002                        # still on top of it


def test_a_rising_platform_lifts_what_rests_on_it():
    world, platform, _ = platform_world()
    world.set_collider_velocity(platform, [0.0, 0.5])
    for _ in range(60):
        world.step(1 / 60)
        top = world.collider_motion(platform)["position"][1] + 0.1
        assert world.positions[0][1] - 0.1 > top - 0.001          # never pushed into it
    assert world.positions[0][1] == pytest.approx(0.7, abs=0.005)
    assert world.velocities[0][1] == pytest.approx(0.5, rel=0.01)


def test_a_target_pose_is_reached_exactly_and_the_collider_then_stops():
    world, platform, _ = platform_world()
    target = [0.3, 0.2]
    world.move_collider(platform, target, angle=0.1)
    world.step(1 / 60)
    m = world.collider_motion(platform)
    np.testing.assert_allclose(m["position"], target, atol=1e-6)
    np.testing.assert_allclose(m["rotation"], [[np.cos(0.1), -np.sin(0.1)], [np.sin(0.1), np.cos(0.1)]], atol=1e-6)
    world.step(1 / 60, 5)
    np.testing.assert_allclose(world.collider_motion(platform)["position"], target, atol=1e-6)
    # The distance query sees it where it is: the box's top centre is now 0.1 above (0.3, 0.2).
    top = np.array(target) + 0.1 * np.array([-np.sin(0.1), np.cos(0.1)])
    assert world.collider_distance([top], platform)[0] == pytest.approx(0.0, abs=1e-5)


def test_a_paddle_pushes_a_particle_instead_of_passing_through_it():
    world = vp.World(dim=2, gravity=(0.0, 0.0))
    paddle = world.add_box([-1.0, 0.0], [0.05, 0.5])
    world.add_particles([[0.0, 0.0]], radius=0.1)
    for _ in range(60):            # 3 m/s to the right, one target a frame
        x = world.collider_motion(paddle)["position"]
        world.move_collider(paddle, [x[0] + 0.05, x[1]])
        world.step(1 / 60)
        assert world.positions[0][0] - 0.1 >= world.collider_motion(paddle)["position"][0] + 0.05 - 0.002
    assert world.velocities[0][0] > 2.9


def test_a_particle_in_a_turning_drum_rises_with_the_wall():
    world = vp.World(dim=2)
    grip = world.add_material(friction=1.0)
    ring = geometry.subtraction(geometry.sphere([0, 0], 2.0), geometry.sphere([0, 0], 1.8))
    drum = world.add_collider(ring, material=grip)
    world.add_particles([[0.0, -1.6]], radius=0.1, material=grip)
    world.step(1 / 60, 30)
    world.set_collider_velocity(drum, angular_velocity=1.0)
    world.step(1 / 60, 15)      # friction takes it to the wall's speed at about mu g: 10 frames
    angle = lambda: np.arctan2(world.positions[0][1], world.positions[0][0])  # noqa: E731
    start = angle()
    world.step(1 / 60, 30)                      # half a second: the wall turns 0.5 rad
    assert angle() - start == pytest.approx(0.5, rel=0.01)
    assert np.linalg.norm(world.positions[0]) == pytest.approx(1.7, abs=2e-3)


def test_the_drum_scene_lifts_its_grains_and_keeps_them_inside():
    # Turning counter-clockwise, the bed climbs the +x side. It sloshes as it goes (its mean
    # x swings between about -0.3 and 0.6 with a period near 2 s), so the climb is read as
    # the average over 4 s; the grains stay inside all along.
    world = drum_scene(600).build()
    climbs = []
    for _ in range(20):
        world.step(1 / 60, 12)
        x, r = world.positions, world.radii
        assert np.all(np.hypot(x[:, 0], x[:, 1]) < 1.0)
        assert (r - world.collider_distance(x)).max() / r.min() < 0.05
        climbs.append(x[:, 0].mean())
    assert np.mean(climbs) > 0.1


def test_moving_colliders_keep_thread_counts_bit_identical():
    hashes = []
    for threads in (1, 2):
        world = drum_scene(600).build(threads=threads, parallel_min_items=1)
        world.step(1 / 60, 40)
        hashes.append(world.state_hash())
    assert hashes[0] == hashes[1]


def test_a_moving_world_saved_mid_turn_continues_bit_for_bit(tmp_path):
    world = drum_scene(300).build()
    world.step(1 / 60, 20)
    twin = pickle.loads(pickle.dumps(world))
    copy = vp.World.from_snapshot(world.snapshot())
    state = world.snapshot(state_only=True)
    loaded = read_scene(save_scene(world, tmp_path / "drum.json")).build()
    world.step(1 / 60, 20)
    for other in (twin, copy, loaded):
        other.step(1 / 60, 20)
        assert other.state_hash() == world.state_hash()
        assert other.collider_motion(0) == world.collider_motion(0)
    rewound = drum_scene(300).build()
    rewound.step(1 / 60, 20)
    rewound.step(1 / 60, 5)
    rewound.restore(state)        # state only: the drum's pose is state, not layout
    rewound.step(1 / 60, 20)
    assert rewound.state_hash() == world.state_hash()


def test_set_pose_teleports_and_carries_nothing():
    world, platform, _ = platform_world()
    world.set_collider_pose(platform, [5.0, 0.0])
    world.step(1 / 60, 30)
    assert abs(world.positions[0][0]) < 1e-6 and world.positions[0][1] < 0   # left behind, falling


def test_a_moving_platform_keeps_its_load_awake_and_it_sleeps_once_stopped():
    world, platform, _ = platform_world()
    world.step(1 / 60, 60)
    assert world.asleep.all()
    world.set_collider_velocity(platform, [0.2, 0.0])
    world.step(1 / 60, 90)
    assert not world.asleep.any()
    world.set_collider_velocity(platform, [0.0, 0.0])
    world.step(1 / 60, 120)
    assert world.asleep.all()


@pytest.mark.parametrize("call, field", [
    (lambda w: w.set_collider_velocity(0, [np.nan, 0.0]), "velocity"),
    (lambda w: w.set_collider_velocity(0, [0.0, 0.0], angular_velocity=np.inf), "angular_velocity"),
    (lambda w: w.move_collider(0, [0.0, 1e12]), "position"),
    (lambda w: w.move_collider(0, [0.0, 0.0], rotation=[[1.0, 0.5], [0.0, 1.0]]), "rotation"),
    (lambda w: w.set_collider_pose(0, [0.0, 0.0], rotation=[[-1.0, 0.0], [0.0, 1.0]]), "rotation"),
    (lambda w: w.set_collider_pivot(0, [np.nan, 0.0]), "pivot"),
])
def test_bad_motion_raises_naming_the_argument_and_changes_nothing(call, field):
    world, _, _ = platform_world()
    before = world.snapshot()
    with pytest.raises(ValueError, match=field):
        call(world)
    assert world.snapshot() == before


def test_motion_of_a_missing_collider_is_an_index_error():
    world, _, _ = platform_world()
    with pytest.raises(IndexError, match="index"):
        world.set_collider_velocity(3, [1.0, 0.0])


def test_recordings_move_a_moving_collider_and_the_pymunk_twin_refuses_it(tmp_path):
    world, platform, _ = platform_world()
    world.set_collider_velocity(platform, [1.0, 0.0])
    recorder = vp.Recorder(world, tmp_path / "platform.rrd")
    for _ in range(3):
        world.step(1 / 60)
        recorder.record()
    recorder.close()
    out = vp.read_recording(tmp_path / "platform.rrd")
    assert {"Transform3D:translation", "Transform3D:mat3x3"} <= out["components"][f"world/colliders/{platform}"]
    from verletpp.pymunk_twin import build_pymunk
    from verletpp.scenes import scene_from_world
    with pytest.raises(ValueError, match="moving colliders"):
        build_pymunk(scene_from_world(world))
