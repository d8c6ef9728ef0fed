"""Camera clearance: how near the camera path comes to the objects, and redrawing a path that comes too near.

Ours, not MOVi-F's: MOVi-F's camera may pass through or brush against an object (its shell r in [8, 12]
overlaps the static spawn box), and a camera a centimetre from a surface sees flow that no sub-frame cap
can bound. With `scene.camera.min_clearance` > 0 a path that comes nearer than that to any object's
collision shape at any rendered frame (0..T-1, objects at their simulated poses) is redrawn, keeping its motion kind,
up to `scene.camera.clearance_tries` times: the MOVi-F camera distribution conditioned on the clearance.
`min_clearance = 0` keeps every first draw, as MOVi-F does.
"""

from __future__ import annotations

import numpy as np
import pybullet
from pybullet_utils.bullet_client import BulletClient
from scipy.spatial.transform import Rotation

from eventkubric.config.settings import Config
from eventkubric.errors import SimulationError
from eventkubric.scene.camera import camera_poses, clip_duration_s, sample_camera
from eventkubric.scene.spec import CameraSpec

PROBE_RADIUS = 1e-3  # m; the camera centre as a sphere (Bullet measures between shapes)
FAR = 1e3  # m; farther than anything in a scene, so every pair reports its distance


def path_clearance(client: BulletClient, bodies: list[int], object_poses: np.ndarray,
                   camera_positions: np.ndarray) -> float:
    """Smallest distance (m) from the camera centre at each row to any body's surface, the bodies posed at
    that row's `object_poses` [K, R, 4, 4] (`camera_positions` [R, 3]); inf without bodies."""
    probe = client.createMultiBody(baseMass=0.0, baseCollisionShapeIndex=client.createCollisionShape(
        pybullet.GEOM_SPHERE, radius=PROBE_RADIUS))
    nearest = np.inf
    try:
        for row, position in enumerate(camera_positions):
            client.resetBasePositionAndOrientation(probe, position.tolist(), [0.0, 0.0, 0.0, 1.0])
            for body, pose in zip(bodies, object_poses[:, row]):
                quaternion = Rotation.from_matrix(pose[:3, :3]).as_quat()  # (x, y, z, w), as Bullet wants
                client.resetBasePositionAndOrientation(body, pose[:3, 3].tolist(), quaternion.tolist())
                for point in client.getClosestPoints(probe, body, FAR):
                    nearest = min(nearest, point[8] + PROBE_RADIUS)
    finally:
        client.removeBody(probe)
    return float(max(nearest, 0.0))


def clear_camera(client: BulletClient, bodies: list[int], object_poses: np.ndarray, camera: CameraSpec,
                 num_frames: int, cfg: Config, rng: np.random.Generator) -> tuple[CameraSpec, float, int]:
    """The first camera path, or redraws of its kind, that keeps `min_clearance` at the rendered frames
    (`object_poses` [K, T+2, 4, 4] are of frames -1..T); with its clearance and the number of redraws.
    No clear path after `clearance_tries` redraws is a (retryable) SimulationError."""
    settings = cfg.scene.camera
    for redraws in range(settings.clearance_tries + 1):
        positions = camera_poses(camera, num_frames)[1:-1, :3, 3]  # the rendered frames 0..T-1
        clearance = path_clearance(client, bodies, object_poses[:, 1:-1], positions)
        if clearance >= settings.min_clearance:
            return camera, clearance, redraws
        camera = sample_camera(rng, settings, camera.width, camera.height,
                               clip_duration_s(num_frames, cfg.render.fps), motion=camera.motion)
    raise SimulationError(f"no {camera.motion} camera path keeps scene.camera.min_clearance "
                          f"{settings.min_clearance} m from the objects after {settings.clearance_tries} "
                          "redraws; the sample can be retried (or lower scene.camera.min_clearance)")
