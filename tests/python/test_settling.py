"""Contacts that hold stacks and piles at rest (the soft step with warm starting), and the
carried impulses that let a saved pile go on resting."""

import numpy as np
import pytest

import verletpp as vp
from verletpp import metrics


def column(n: int, dim: int) -> vp.World:
    world = vp.World(dim=dim)
    x = np.zeros((n, dim))
    x[:, 1] = 0.1 + 0.2 * np.arange(n)          # touching, radius 0.1
    world.add_particles(x, radius=0.1)
    world.add_half_plane(np.zeros(dim), np.eye(dim)[1])
    return world


@pytest.mark.parametrize("dim", [2, 3])
def test_a_column_of_20_spheres_stands_with_every_overlap_under_1_percent(dim):
    # A contact under the weight of k spheres gives way by about 2 k g / (2 pi 150 Hz)^2
    # (the soft contact's spring, both sides moving): 0.42 mm = 0.42% of r at the bottom.
    world = column(20, dim)
    world.step(1 / 60, 600)
    y = world.positions[:, 1].astype(np.float64)
    gaps = np.diff(y) - 0.2
    assert gaps.min() > -0.01 * 0.1
    assert y[0] > 0.1 * (1 - 0.01)                       # the floor: under 1% of r
    assert np.abs(world.positions[:, 0]).max() == 0.0    # it stays a column
    assert np.abs(world.velocities).max() < 1e-3


@pytest.mark.parametrize("dim", [2, 3])
def test_a_poured_pile_comes_to_rest(dim):
    """2000 mixed spheres (friction 0.5) poured into a box: at rest by frame 300, overlaps
    under 5% of the smaller radius, nothing inside a wall. Before the soft step such a pile
    boiled (speeds up to max_push_speed at its bottom, for ever)."""
    world = vp.pile(2000, dim, radius_spread=0.4).build()
    world.step(1 / 60, 300)
    q = metrics.world_quality(world)
    speed = np.linalg.norm(world.velocities, axis=1)
    assert speed.max() < 0.05
    assert q["max_overlap"] < 0.05 and q["max_penetration"] < 0.01 and q["escaped"] == 0


def test_the_packaged_pile_rests_within_5_percent_of_r_at_the_defaults():
    """Issue 9's target: 10k mixed spheres poured 100 layers deep, frame 600. The deepest
    overlaps are the smallest spheres' at the bottom (lightest, so softest: a contact's spring
    is its pair's mass times (2 pi hertz)^2); 6.7% of r at 8 substeps x 120 Hz, 4.3% at the
    default 10 x 150 Hz."""
    world = vp.read_scene("pile").build()
    world.step(1 / 60, 600)
    q = metrics.world_quality(world)
    assert q["max_overlap"] < 0.05 and q["max_penetration"] < 0.01 and q["escaped"] == 0
    assert q["kinetic_energy"] < 1.0 and q["max_speed"] < 0.05


@pytest.mark.parametrize("settings", [{}, {"substeps": 8, "iterations": 4}])
def test_a_leaning_stack_of_two_on_a_slope_comes_to_rest(settings):
    """A sphere leaning 16 degrees on another that rests on a plane tilted 7.5 degrees (found
    in a pour onto a mesh). The pairs' solve took back part of a warm start that the floor
    had absorbed and lifted the bottom sphere off: both hopped at 0.02 m/s for ever, until the
    colliders were solved again after the pairs."""
    world = vp.World(dim=3, sleep=False, **settings)
    rough = world.add_material(friction=0.5)
    normal = np.array([-0.1087, 0.9914, 0.0733])
    normal /= np.linalg.norm(normal)
    r = 0.0427
    bottom = normal * r
    lean = np.array([-0.027, 0.092, 0.0094])
    world.add_half_plane(np.zeros(3), normal, material=rough)
    world.add_particles([bottom, bottom + 2.25 * r * lean / np.linalg.norm(lean)], radius=r, material=rough)
    world.step(1 / 60, 120)
    fastest = 0.0
    for _ in range(60):
        world.step(1 / 60)
        fastest = max(fastest, float(np.linalg.norm(world.velocities, axis=1).max()))
    assert fastest < 1e-3


def test_a_saved_pile_goes_on_resting(tmp_path):
    # The warm start is state: a pile saved without its impulses would sag and bounce back.
    world = vp.pile(500, 2, radius_spread=0.4).build()
    world.step(1 / 60, 240)
    carried = world.contact_impulses()
    assert len(carried["ids"]) > 400 and (carried["normal"] > 0).all()
    again = vp.load_scene(vp.save_scene(world, tmp_path / "pile.json"))
    restored = again.contact_impulses()
    np.testing.assert_array_equal(restored["ids"], carried["ids"])
    np.testing.assert_allclose(restored["normal"], carried["normal"], rtol=1e-6)
    world.step(1 / 60, 30)
    again.step(1 / 60, 30)
    assert again.state_hash() == world.state_hash()
    assert np.linalg.norm(again.velocities, axis=1).max() < 0.05


@pytest.mark.parametrize("change, field", [
    (lambda c: c["ids"].__setitem__((0, 1), 10 ** 6), "b\\[0\\]"),
    (lambda c: c["ids"].__setitem__((1, 1), c["ids"][1, 0]), "b\\[1\\] must differ"),
    (lambda c: c["normal"].__setitem__(2, -1.0), "normal\\[2\\]"),
    (lambda c: c["tangent"].__setitem__((3, 0), np.nan), "tangent"),
])
def test_bad_contact_impulses_are_refused_and_change_nothing(change, field):
    world = vp.pile(200, 2).build()
    world.step(1 / 60, 120)
    before = world.contact_impulses()
    spoiled = {k: v.copy() for k, v in before.items()}
    change(spoiled)
    with pytest.raises((ValueError, IndexError), match=field):
        world.set_contact_impulses(spoiled["ids"], spoiled["normal"], spoiled["tangent"])
    after = world.contact_impulses()
    for key in before:
        np.testing.assert_array_equal(after[key], before[key])
