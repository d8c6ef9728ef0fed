"""Camera sampling (Kubric MOVi-F motions), per-frame poses and intrinsics.

Poses are camera-to-world in OpenCV axes (x right, y down, z forward) with world z up. The motion is a
function of time: the camera is at the start at frame 0 (t = 0) and at the end at the last rendered frame
(t = (T - 1) / fps), linearly in t in between and continued linearly to frames -1 and T, so the same scene
rendered at another frame rate over the same duration follows the same path.
"""

from __future__ import annotations

import numpy as np

from eventkubric.config.settings import CameraConfig
from eventkubric.errors import SimulationError
from eventkubric.scene.spec import CameraSpec

WORLD_UP = np.array([0.0, 0.0, 1.0])
TURN_RATE_STEPS = 512  # parts of the path on which `peak_turn_rate` measures; a fast roll lasts ~1/100 of it


def _in_shell(point: np.ndarray, cfg: CameraConfig) -> bool:
    radius = float(np.linalg.norm(point))
    return cfg.shell_radius[0] <= radius <= cfg.shell_radius[1] and point[2] > cfg.min_height


def _unit_vector(rng: np.random.Generator) -> np.ndarray:
    v = rng.normal(size=3)
    return v / np.linalg.norm(v)


def _sample_in_shell(rng: np.random.Generator, cfg: CameraConfig) -> np.ndarray:
    """Uniform direction, uniform radius in the shell, above `min_height` (rejection)."""
    while True:
        point = _unit_vector(rng) * rng.uniform(*cfg.shell_radius)
        if point[2] > cfg.min_height:
            return point


def _sample_in_ball(rng: np.random.Generator, radius: float, max_z: float = np.inf) -> np.ndarray:
    while True:
        point = rng.uniform(-radius, radius, size=3)
        if np.linalg.norm(point) <= radius and point[2] < max_z:
            return point


def _linear_motion(rng: np.random.Generator, cfg: CameraConfig) -> tuple[np.ndarray, np.ndarray]:
    """Start in the shell, move U(0, max) in a random direction; resampled until the end is in the shell."""
    length = rng.uniform(0.0, cfg.max_linear_move)
    while True:
        start = _sample_in_shell(rng, cfg)
        end = start + _unit_vector(rng) * length
        if _in_shell(end, cfg):
            return start, end


def _panning_targets(rng: np.random.Generator, cfg: CameraConfig) -> tuple[np.ndarray, np.ndarray]:
    """Look-at line from `start` through `through`, extended by U(pan_extend); reversed with p = 0.5."""
    start = _sample_in_ball(rng, cfg.pan_start_radius, max_z=1.0)
    through = _sample_in_ball(rng, cfg.pan_through_radius)
    end = through + rng.uniform(*cfg.pan_extend) * (through - start)
    if rng.uniform() < 0.5:
        start, end = end, start
    return start, end


def _draw_path(rng: np.random.Generator, cfg: CameraConfig, width: int, height: int, motion: str) -> CameraSpec:
    origin = np.zeros(3)
    if motion == "linear":
        position_start, position_end = _linear_motion(rng, cfg)
        look_start, look_end = origin, origin
    else:
        position_start = _sample_in_shell(rng, cfg)
        position_end = position_start
        look_start, look_end = _panning_targets(rng, cfg)

    def tup(v: np.ndarray) -> tuple[float, float, float]:
        return tuple(float(c) for c in v)

    return CameraSpec(focal_mm=cfg.focal_mm, sensor_width_mm=cfg.sensor_width_mm, width=width, height=height,
                      motion=motion, position_start=tup(position_start), position_end=tup(position_end),
                      look_at_start=tup(look_start), look_at_end=tup(look_end))


def sample_camera(rng: np.random.Generator, cfg: CameraConfig, width: int, height: int, duration_s: float,
                  motion: str | None = None) -> CameraSpec:
    """Linear motion looking at the origin with p = linear_probability, else a fixed camera panning.

    `motion` ("linear" or "panning") skips the choice: a redraw of the same kind (`scene.clearance`).
    A path that turns faster than `cfg.max_turn_rate` (deg/s over the clip's `duration_s`) is redrawn,
    keeping its kind, up to `cfg.clearance_tries` times (docs/scene.md, "Camera turn rate")."""
    if motion is None:
        motion = "linear" if rng.uniform() < cfg.linear_probability else "panning"
    for _ in range(cfg.clearance_tries + 1):
        camera = _draw_path(rng, cfg, width, height, motion)
        if not cfg.max_turn_rate or peak_turn_rate(camera, duration_s) <= cfg.max_turn_rate:
            return camera
    raise SimulationError(f"no {motion} camera path turns slower than scene.camera.max_turn_rate "
                          f"{cfg.max_turn_rate} deg/s after {cfg.clearance_tries} redraws; the sample can be "
                          "retried (or raise scene.camera.max_turn_rate)")


def clip_duration_s(num_frames: int, fps: float) -> float:
    """Seconds from frame 0 to the last rendered frame: the path's duration at any frame rate."""
    return (num_frames - 1) / fps


def peak_turn_rate(camera: CameraSpec, duration_s: float, steps: int = TURN_RATE_STEPS) -> float:
    """Fastest rotation of the camera over the rendered clip (deg/s), roll included.

    Looking at a target with world z up, a view that passes near straight down rolls about its axis
    fast: MOVi-F's panning camera can spin the image corners by hundreds of pixels per frame, more than
    any sub-frame cap bounds. Measured on `steps` equal parts of the path, so it is the same at every
    frame rate (the path is a function of time)."""
    rotations = np.stack([_pose(camera, f)[:3, :3] for f in np.linspace(0.0, 1.0, steps + 1)])
    relative = np.einsum("tji,tjk->tik", rotations[:-1], rotations[1:])
    cosine = (np.trace(relative, axis1=1, axis2=2) - 1.0) / 2.0
    return float(np.degrees(np.arccos(np.clip(cosine, -1.0, 1.0)).max()) * steps / duration_s)


def look_at(position: np.ndarray, target: np.ndarray) -> np.ndarray:
    """Camera-to-world 4x4 (OpenCV axes) at `position` looking at `target`, image up towards world +z."""
    forward = np.asarray(target, float) - np.asarray(position, float)
    forward /= np.linalg.norm(forward)
    right = np.cross(forward, WORLD_UP)
    if np.linalg.norm(right) < 1e-9:  # looking straight up or down: any horizontal right axis works
        right = np.cross(forward, [0.0, 1.0, 0.0])
    right /= np.linalg.norm(right)
    down = np.cross(forward, right)
    pose = np.eye(4)
    pose[:3, 0], pose[:3, 1], pose[:3, 2], pose[:3, 3] = right, down, forward, position
    return pose


def camera_poses(camera: CameraSpec, num_frames: int) -> np.ndarray:
    """[T+2, 4, 4] camera-to-world for frames -1..T; row r is frame r - 1.

    Frame k's fraction of the path is t_k / duration = (k / fps) / ((T - 1) / fps) = k / (T - 1), computed
    from the integers so that frame k at 48 fps and frame 8k at 384 fps get the same pose bit for bit.
    """
    fractions = np.arange(-1, num_frames + 1) / (num_frames - 1)
    return np.stack([_pose(camera, f) for f in fractions])


def _pose(camera: CameraSpec, fraction: float) -> np.ndarray:
    """Camera-to-world at `fraction` of the path (0: frame 0, 1: the last rendered frame)."""
    p0, p1 = np.array(camera.position_start), np.array(camera.position_end)
    t0, t1 = np.array(camera.look_at_start), np.array(camera.look_at_end)
    return look_at(p0 + fraction * (p1 - p0), t0 + fraction * (t1 - t0))


def intrinsics(camera: CameraSpec) -> np.ndarray:
    """K in pixels: square pixels, the sensor width spans the image width, pixel centres at integers."""
    fx = camera.focal_mm / camera.sensor_width_mm * camera.width
    return np.array([[fx, 0.0, (camera.width - 1) / 2.0],
                     [0.0, fx, (camera.height - 1) / 2.0],
                     [0.0, 0.0, 1.0]])
