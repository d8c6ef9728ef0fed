"""Poses at any time from poses recorded at every physics step, so motion does not depend on the frame rate.

The simulation steps at the fixed rate `physics.step_hz` whatever `render.fps` is; a frame time that falls
between two steps gets its pose interpolated: position linearly, rotation by slerp (constant angular
velocity over the 1/240 s step). A frame time on a step (every frame at 48 fps, every 8th at 384 fps)
takes that step's pose unchanged, bit for bit.
"""

from __future__ import annotations

import numpy as np

from eventkubric.scene.placement import pose_matrix

ON_STEP = 1e-9  # a step position this close to an integer is that step (float noise of r * step_hz / fps)


def frame_steps(num_frames: int, fps: float, step_hz: float, lead_steps: int) -> np.ndarray:
    """Position in physics steps (counted from the throw) of frames -1..T, frame r being at r / fps s."""
    rows = np.arange(-1, num_frames + 1, dtype=np.float64)
    return rows * step_hz / fps + lead_steps


def slerp(q0: np.ndarray, q1: np.ndarray, u: float) -> np.ndarray:
    """Shortest-path spherical interpolation of unit quaternions (any component order), u in [0, 1]."""
    dot = float(np.dot(q0, q1))
    if dot < 0.0:
        q1, dot = -q1, -dot
    if dot > 0.9995:  # nearly equal: the linear blend is exact to float precision
        q = q0 + u * (q1 - q0)
        return q / np.linalg.norm(q)
    angle = np.arccos(dot)
    return (np.sin((1 - u) * angle) * q0 + np.sin(u * angle) * q1) / np.sin(angle)


def poses_at(positions: np.ndarray, quaternions_wxyz: np.ndarray, steps: np.ndarray) -> np.ndarray:
    """[K, len(steps), 4, 4] world-from-object poses at fractional step positions.

    `positions` [K, S, 3] and `quaternions_wxyz` [K, S, 4] are the states after 0..S-1 steps. Steps before
    0 (frame -1 at a rate below 1 / lead) take the state at the throw.
    """
    num_objects, num_states = positions.shape[:2]
    out = np.empty((num_objects, len(steps), 4, 4))
    for j, step in enumerate(np.clip(steps, 0.0, num_states - 1)):
        nearest = int(round(step))
        if abs(step - nearest) < ON_STEP:
            i, u = nearest, 0.0
        else:
            i = int(np.floor(step))
            u = step - i
        for k in range(num_objects):
            if u == 0.0:
                out[k, j] = pose_matrix(positions[k, i], quaternions_wxyz[k, i])
            else:
                position = (1 - u) * positions[k, i] + u * positions[k, i + 1]
                out[k, j] = pose_matrix(position, slerp(quaternions_wxyz[k, i], quaternions_wxyz[k, i + 1], u))
    return out
