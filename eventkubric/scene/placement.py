"""Rigid-transform helpers and spawn positions shared by scene sampling and the physics stage."""

from __future__ import annotations

import numpy as np


def random_quaternion(rng: np.random.Generator) -> tuple[float, float, float, float]:
    """Uniformly distributed rotation as (w, x, y, z), with w >= 0."""
    q = rng.normal(size=4)
    q /= np.linalg.norm(q)
    if q[0] < 0:
        q = -q
    return tuple(float(c) for c in q)


def quaternion_matrix(q: tuple[float, float, float, float]) -> np.ndarray:
    """3x3 rotation of a unit quaternion (w, x, y, z)."""
    w, x, y, z = q
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])


def pose_matrix(position, quaternion_wxyz) -> np.ndarray:
    """World-from-object 4x4 (rigid; the object's scale is applied to the mesh before it)."""
    pose = np.eye(4)
    pose[:3, :3] = quaternion_matrix(quaternion_wxyz)
    pose[:3, 3] = position
    return pose


def position_range(points: np.ndarray, rotation: tuple[float, float, float, float], box_min, box_max,
                   scale: float) -> tuple[np.ndarray, np.ndarray]:
    """Where the object's centre may go so its rotated, scaled bounding box stays in the spawn box.

    On an axis where the object is larger than the box the range collapses to the box centre on that axis.
    """
    rotated = (scale * points) @ quaternion_matrix(rotation).T
    low = np.asarray(box_min, float) - rotated.min(axis=0)
    high = np.asarray(box_max, float) - rotated.max(axis=0)
    middle = (np.asarray(box_min, float) + np.asarray(box_max, float)) / 2.0
    too_big = low > high
    low = np.where(too_big, middle, low)
    high = np.where(too_big, middle, high)
    return low, high


def sample_position(rng: np.random.Generator, low: np.ndarray, high: np.ndarray) -> tuple[float, float, float]:
    return tuple(float(c) for c in rng.uniform(low, high))
