"""Breaking by load: a distance constraint's tension (N) against its break_force, closed forms."""

import json

import numpy as np
import pytest

import verletpp as vp

G = 9.81


def hanging_chain(links: int, mass: float, substeps: int = 8, **constraint_options):
    """A kinematic anchor with `links` particles of `mass` hanging below it, 0.3 m apart."""
    world = vp.World(dim=2, substeps=substeps)
    n = links + 1
    ids = world.add_particles(np.c_[np.zeros(n), -0.3 * np.arange(n)], radius=0.05, mass=mass,
                              kinematic=np.arange(n) == 0)
    world.add_distance_constraints(np.c_[ids[:-1], ids[1:]], **constraint_options)
    return world


@pytest.mark.parametrize("substeps", [8, 16])
def test_each_link_carries_the_weight_below_it(substeps):
    world = hanging_chain(12, 0.5, substeps)
    world.step(1 / 60, 180)
    expected = (12 - np.arange(12)) * 0.5 * G
    np.testing.assert_allclose(world.constraint_tensions(), expected, rtol=0.01)


@pytest.mark.parametrize("substeps", [8, 16])
def test_a_loaded_chain_breaks_at_its_top_link_at_the_closed_form_load(substeps):
    """Every link holds 120 N; 8 kg hang below the top link, so with gravity ramped up it must
    break first, alone, at g = 120 / 8 = 15 m/s^2 (2%)."""
    world = hanging_chain(8, 1.0, substeps, break_force=120.0)
    g = 10.0
    while not len(world.broken_constraints[0]) and g < 25:
        g += 0.01
        world.gravity = (0.0, -g)
        world.step(1 / 60)
    ids, _ = world.broken_constraints
    assert ids.tolist() == [0]
    assert g == pytest.approx(15.0, rel=0.02)


def test_a_heavy_load_breaks_a_rigid_link_that_its_strain_would_never_break():
    """A rigid link's strain is the solver's residual (here far below 1%), its tension the load."""
    world = hanging_chain(1, 50.0, break_force=400.0)     # 490 N > 400 N
    world.step(1 / 60, 30)
    assert world.constraint_counts["distance"] == 0
    light = hanging_chain(1, 30.0, break_force=400.0)     # 294 N holds
    light.step(1 / 60, 120)
    assert light.constraint_counts["distance"] == 1
    assert light.constraint_tensions()[0] == pytest.approx(30.0 * G, rel=0.01)


def test_break_force_is_saved_and_read_back(tmp_path):
    world = hanging_chain(3, 1.0, break_force=[50.0, 60.0, 70.0])
    path = vp.save_scene(world, tmp_path / "chain.json")
    assert [c["break_force"] for c in json.loads(path.read_text())["distance_constraints"]] == [50.0, 60.0, 70.0]
    again = vp.load_scene(path)
    np.testing.assert_array_equal(again.distance_constraints["break_force"], [50.0, 60.0, 70.0])
    world.step(1 / 60, 30)
    again.step(1 / 60, 30)
    assert again.state_hash() == world.state_hash()


@pytest.mark.parametrize("bad", [-1.0, float("nan"), float("inf")])
def test_a_bad_break_force_names_the_argument_and_changes_nothing(bad):
    world = hanging_chain(2, 1.0)
    before = (world.state_hash(), world.constraint_counts["distance"])
    with pytest.raises(ValueError, match="break_force"):
        world.add_distance_constraints([[0, 2]], break_force=bad)
    assert (world.state_hash(), world.constraint_counts["distance"]) == before
