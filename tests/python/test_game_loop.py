"""advance and interpolated_positions: fixed frames in a variable-rate loop, drawn smoothly."""

import math

import numpy as np
import pytest

import verletpp as vp


def falling(n=5, dim=2):
    world = vp.World(dim=dim)
    world.add_particles(np.c_[np.arange(n) * 1.0, np.full(n, 10.0), np.zeros((n, dim - 2))], radius=0.1)
    return world


def test_advance_runs_whole_frames_and_returns_the_leftover():
    world, twin = falling(), falling()
    alphas = [world.advance(0.01) for _ in range(5)]          # 50 ms at 60 Hz: 3 frames, 0.0 ms left
    twin.step(1 / 60, 3)
    assert world.state_hash() == twin.state_hash()
    # 10, 20, 30, 40, 50 ms accumulated: 0, 1, 1, 2, 3 frames run; alpha = leftover / dt.
    expected = [(t - f / 60) * 60 for t, f in zip((0.01, 0.02, 0.03, 0.04, 0.05), (0, 1, 1, 2, 3))]
    assert alphas == pytest.approx(expected, abs=1e-9)
    assert all(0 <= a < 1 for a in alphas)


def test_a_stall_runs_at_most_max_frames_and_drops_the_rest():
    world, twin = falling(), falling()
    alpha = world.advance(10.0, max_frames=4)                  # a 10 s stall
    twin.step(1 / 60, 4)
    assert world.state_hash() == twin.state_hash() and 0 <= alpha < 1
    world.advance(1 / 60 * 0.5)                                 # the dropped time does not come back
    assert world.state_hash() == twin.state_hash()


def test_interpolation_is_exact_at_0_and_1_and_linear_between():
    world, twin = falling(), falling()
    world.advance(1 / 60 * 2.5)
    twin.step(1 / 60, 1)                                       # where the last frame began
    start, end = twin.positions.copy(), world.positions.copy()
    assert not np.array_equal(start, end)
    np.testing.assert_array_equal(world.interpolated_positions(0.0), start)
    np.testing.assert_array_equal(world.interpolated_positions(1.0), end)
    out = np.empty_like(end)
    for a in (0.25, 0.5, 0.9):
        result = world.interpolated_positions(a, out=out)
        assert result is out
        np.testing.assert_allclose(out, start + a * (end - start), rtol=0, atol=1e-6)
    with pytest.raises(ValueError, match="alpha"):
        world.interpolated_positions(1.5)
    with pytest.raises(ValueError, match="out"):
        world.interpolated_positions(0.5, out=np.empty((2, 2), np.float32))


def test_before_any_frame_or_after_adding_particles_it_draws_the_current_state():
    world = falling()
    np.testing.assert_array_equal(world.interpolated_positions(0.3), world.positions)
    world.advance(0.05)
    world.add_particles([[0.0, 20.0]], radius=0.1)
    np.testing.assert_array_equal(world.interpolated_positions(0.3), world.positions)


@pytest.mark.parametrize("dim", [2, 3])
def test_body_rotations_interpolate_between_frames(dim):
    def spinning():
        world = vp.World(dim=dim, gravity=(0.0,) * dim)
        z = (0.0,) * (dim - 2)
        ids = world.add_particles([[0.0, 0.0, *z], [1.0, 0.0, *z], [0.0, 0.5, *z]], radius=0.1)
        world.add_shape_group(ids)
        spin = np.array([[0.0, -1.0, *z], [0.0, 1.0, *z], [-1.0, 0.0, *z]]) * 3.0   # about the z axis
        world.set_velocities(spin, ids)
        return world

    world, twin = spinning(), spinning()
    world.advance(1 / 60 * 3.5)
    twin.step(1 / 60, 2)                                       # where the last frame began
    start, end = np.asarray(twin.shape_groups["rotations"]), np.asarray(world.shape_groups["rotations"])
    np.testing.assert_allclose(world.interpolated_rotations(0.0), start, atol=1e-6)
    np.testing.assert_allclose(world.interpolated_rotations(1.0), end, atol=1e-6)
    middle = world.interpolated_rotations(0.5)
    if dim == 2:
        assert middle[0] == pytest.approx(0.5 * (start[0] + end[0]), abs=1e-6)
    else:
        assert np.linalg.norm(middle[0]) == pytest.approx(1.0, abs=1e-6)
        angle = lambda q: 2 * math.atan2(np.linalg.norm(q[:3]), q[3])
        assert angle(start[0]) < angle(middle[0]) < angle(end[0])


def test_bad_arguments_raise():
    world = falling()
    for bad in (-1.0, float("nan"), "1"):
        with pytest.raises(ValueError, match="real_seconds"):
            world.advance(bad)
    with pytest.raises(ValueError, match="max_frames"):
        world.advance(0.1, max_frames=0)
    with pytest.raises(ValueError, match="dt"):
        world.advance(0.1, dt=0.0)
    before = world.state_hash()
    assert world.advance(0.001) == pytest.approx(0.06) and world.state_hash() == before
    for bad in (np.empty((5, 2)), np.empty((5, 3), np.float32), np.empty((2, 5), np.float32).T):
        with pytest.raises(ValueError, match="out"):
            world.interpolated_positions(0.5, out=bad)


def test_the_realtime_demo_runs_fixed_frames_between_drawings():
    """The demo's loop on a clock that moves 1/120 s a reading (it reads it twice a drawing):
    physics frames are the clock time over dt (within one), every drawing's alpha in [0, 1)."""
    from verletpp import realtime

    ticks = iter(np.arange(0, 10_000) / 120.0)
    result = realtime.run("reference", seconds=1.0, clock=lambda: float(next(ticks)), display=False)
    assert not result["interactive"] and result["drawings"] >= 50
    assert abs(result["frames"] - result["elapsed"] * 60) <= 1.0
    assert np.all((result["alphas"] >= 0) & (result["alphas"] < 1))


def test_demo_realtime_from_the_command_line(capsys, monkeypatch):
    from verletpp.cli import main

    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    assert main(["demo", "--realtime", "--seconds", "0.3"]) == 0
    out = capsys.readouterr().out
    assert "physics frames" in out and "offscreen" in out
    assert main(["demo", "--realtime", "--seconds", "-1"]) == 2
