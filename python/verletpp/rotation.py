"""Rotations as the engine and its files store them: a 2D angle (radians, counter-clockwise),
a 3D unit quaternion in x, y, z, w order, or a matrix whose columns are the turned axes.

The one place that converts between them, so that colliders, shape groups, builders and the
recorder agree on conventions (quaternion order, sign of the angle).
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

__all__ = ["angle_matrix", "rotation_matrix", "quaternion_from_matrix", "quaternion_z_to"]


def angle_matrix(angle: float) -> npt.NDArray[np.float64]:
    """The 2x2 matrix that turns by `angle` radians counter-clockwise."""
    c, s = math.cos(float(angle)), math.sin(float(angle))
    return np.array([[c, -s], [s, c]])


def rotation_matrix(rotation: float | npt.ArrayLike, dim: int) -> npt.NDArray[np.float64]:
    """A shape group's rotation as a matrix: 2D from its angle, 3D from its xyzw quaternion."""
    r = np.atleast_1d(np.asarray(rotation, np.float64))
    if dim == 2:
        return angle_matrix(r[0])
    x, y, z, w = r
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def quaternion_from_matrix(r: npt.ArrayLike) -> npt.NDArray[np.float64]:
    """xyzw unit quaternion of a 3x3 proper rotation matrix."""
    m = np.asarray(r, np.float64)
    trace = m[0, 0] + m[1, 1] + m[2, 2]
    # Divide by the largest of the four candidate terms, so that s never nears 0.
    if trace > 0:
        s = 2.0 * math.sqrt(trace + 1.0)
        q = [(m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s, 0.25 * s]
    elif m[0, 0] > m[1, 1] and m[0, 0] > m[2, 2]:
        s = 2.0 * math.sqrt(1.0 + m[0, 0] - m[1, 1] - m[2, 2])
        q = [0.25 * s, (m[0, 1] + m[1, 0]) / s, (m[0, 2] + m[2, 0]) / s, (m[2, 1] - m[1, 2]) / s]
    elif m[1, 1] > m[2, 2]:
        s = 2.0 * math.sqrt(1.0 + m[1, 1] - m[0, 0] - m[2, 2])
        q = [(m[0, 1] + m[1, 0]) / s, 0.25 * s, (m[1, 2] + m[2, 1]) / s, (m[0, 2] - m[2, 0]) / s]
    else:
        s = 2.0 * math.sqrt(1.0 + m[2, 2] - m[0, 0] - m[1, 1])
        q = [(m[0, 2] + m[2, 0]) / s, (m[1, 2] + m[2, 1]) / s, 0.25 * s, (m[1, 0] - m[0, 1]) / s]
    out = np.array(q)
    return out / np.linalg.norm(out)


def quaternion_z_to(direction: npt.ArrayLike) -> npt.NDArray[np.float64]:
    """xyzw unit quaternion of the shortest rotation taking +z onto `direction`."""
    d = np.asarray(direction, np.float64)
    length = float(np.linalg.norm(d))
    if length == 0:
        return np.array([0.0, 0.0, 0.0, 1.0])
    u = d / length
    if u[2] < -1.0 + 1e-12:                      # opposite: half a turn about x
        return np.array([1.0, 0.0, 0.0, 0.0])
    q = np.array([-u[1], u[0], 0.0, 1.0 + u[2]])  # (z x u, 1 + z.u), normalised
    return q / np.linalg.norm(q)
