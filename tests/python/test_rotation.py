"""verletpp.rotation: angles, quaternions and matrices agree with each other."""

import math

import numpy as np

from verletpp.rotation import angle_matrix, quaternion_from_matrix, quaternion_z_to, rotation_matrix


def test_a_matrix_gives_back_its_quaternion():
    rng = np.random.default_rng(1)
    for _ in range(50):
        q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
        q *= np.sign(np.linalg.det(q))                  # a proper rotation
        np.testing.assert_allclose(rotation_matrix(quaternion_from_matrix(q), 3), q, atol=1e-9)


def test_the_shortest_turn_takes_z_onto_the_direction():
    for direction in ([0, 0, 1], [0, 0, -1], [1, 0, 0], [0.3, -2, 0.5], [0, 1e-9, -1]):
        u = np.array(direction, float) / np.linalg.norm(direction)
        np.testing.assert_allclose(rotation_matrix(quaternion_z_to(u), 3) @ [0, 0, 1], u, atol=1e-9)
    np.testing.assert_array_equal(quaternion_z_to([0.0, 0.0, 0.0]), [0, 0, 0, 1])   # no direction: no turn


def test_a_2d_angle_turns_counter_clockwise():
    np.testing.assert_allclose(angle_matrix(math.pi / 2) @ [1, 0], [0, 1], atol=1e-12)
    np.testing.assert_array_equal(rotation_matrix(0.3, 2), angle_matrix(0.3))
    np.testing.assert_array_equal(rotation_matrix([0.3], 2), angle_matrix(0.3))
