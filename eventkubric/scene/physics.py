"""Stage 2: rigid-body simulation of a sampled scene with PyBullet (Kubric MOVi-F procedure).

Static objects are placed one by one without overlap, settled (high friction, no bounce), stopped, given
their final contact parameters and then held still (mass 0: they still block and bounce dynamic objects
but never move, as the paper's static/dynamic split assumes); then the dynamic objects are placed and
thrown. Motion is a function of time: the world steps at the fixed `physics.step_hz` for any frame rate,
settling lasts seconds, and the poses of frames -1..T are read off the recorded steps at the frames' times
(`timeline`). Last, a camera path that comes nearer to an object than `scene.camera.min_clearance` is
redrawn (`clearance`). Each call owns one DIRECT client, so it is safe in worker processes.
"""

from __future__ import annotations

import os

import numpy as np

from eventkubric.native_output import native_output_to

with native_output_to(None):  # PyBullet's banner and 'argv[0]=' lines
    import pybullet
    from pybullet_utils.bullet_client import BulletClient

from eventkubric.config.settings import Config, PhysicsConfig
from eventkubric.errors import AssetError, InputError, SimulationError
from eventkubric.scene.camera import camera_poses, intrinsics
from eventkubric.scene.clearance import clear_camera
from eventkubric.scene.collision import collision_vertices
from eventkubric.scene.placement import position_range, sample_position
from eventkubric.scene.sampling import spawn_box
from eventkubric.scene.spec import CameraSpec, ObjectSpec, SceneSpec, Trajectories
from eventkubric.scene.timeline import frame_steps, poses_at

FLOOR_DEPTH_LIMIT = -1.0  # m; an object centre below this fell through the floor
# Dynamic objects are thrown this long before frame 0: frame -1 at the paper's 48 fps, so flow is defined
# at frame 0; fixed in seconds so the throw does not move with the frame rate.
PREROLL_S = 1.0 / 48.0
REST_CHECK_S = 1.0 / 48.0  # how often settling looks at the speeds
STACK_GAP = 0.01  # m between an object lifted above the others (`stack_above`) and the highest of them


def steps_for(seconds: float, step_hz: float) -> int:
    """Whole physics steps in a span of seconds."""
    return int(round(seconds * step_hz))


class _World:
    """One PyBullet client with the floor; bodies are added in spec order."""

    def __init__(self, cfg: Config, time_step: float):
        with native_output_to(None):  # PyBullet's banner and 'argv[0]=' lines
            self.client = BulletClient(connection_mode=pybullet.DIRECT)
        self.physics = cfg.physics
        c = self.client
        c.setGravity(0.0, 0.0, cfg.physics.gravity)
        c.setTimeStep(time_step)
        c.setPhysicsEngineParameter(deterministicOverlappingPairs=1)
        floor_shape = c.createCollisionShape(pybullet.GEOM_PLANE)
        self.floor = c.createMultiBody(baseMass=0.0, baseCollisionShapeIndex=floor_shape)
        c.changeDynamics(self.floor, -1, lateralFriction=cfg.physics.floor_friction,
                         restitution=cfg.physics.floor_restitution, contactProcessingThreshold=0.0)
        self.bodies: list[int] = []

    def add(self, obj: ObjectSpec, friction: float, restitution: float) -> int:
        c = self.client
        if not os.path.isfile(obj.collision_path):
            raise AssetError(f"collision shape '{obj.collision_path}' of '{obj.asset_id}' does not exist; "
                             "sample the scene again on this machine (assets are cached per machine)")
        try:
            shape = c.createCollisionShape(pybullet.GEOM_MESH, fileName=obj.collision_path,
                                           meshScale=[obj.scale] * 3)
        except pybullet.error:
            raise AssetError(f"PyBullet cannot load collision shape '{obj.collision_path}' of "
                             f"'{obj.asset_id}'; delete that cache folder to rebuild it") from None
        w, x, y, z = obj.rotation
        body = c.createMultiBody(baseMass=obj.mass, baseCollisionShapeIndex=shape, basePosition=obj.position,
                                 baseOrientation=[x, y, z, w], useMaximalCoordinates=True)
        c.changeDynamics(body, -1, lateralFriction=friction, restitution=restitution,
                         contactProcessingThreshold=0.0)
        if obj.inertia_diagonal is not None:  # else Bullet's bounding-box estimate
            c.changeDynamics(body, -1, mass=obj.mass, localInertiaDiagonal=list(obj.inertia_diagonal))
        self.bodies.append(body)
        return body

    def overlaps(self, body: int) -> bool:
        others = [self.floor] + [b for b in self.bodies if b != body]
        return any(self.client.getClosestPoints(body, other, 0.0) for other in others)

    def place(self, body: int, obj: ObjectSpec, rng: np.random.Generator, cfg: Config) -> np.ndarray:
        """Resample the position in the object's spawn box until it touches nothing (Kubric: 100 tries),
        else stack it above everything placed so far."""
        orientation = self.client.getBasePositionAndOrientation(body)[1]
        box = spawn_box(cfg.scene, obj.is_dynamic)
        low, high = position_range(collision_vertices(obj.collision_path), obj.rotation, *box, obj.scale)
        position = np.asarray(obj.position, float)
        for _ in range(cfg.scene.spawn_tries):
            self.client.resetBasePositionAndOrientation(body, position.tolist(), orientation)
            if not self.overlaps(body):
                return position
            position = np.asarray(sample_position(rng, low, high))
        return self.stack_above(body, obj, position, orientation)

    def stack_above(self, body: int, obj: ObjectSpec, position: np.ndarray, orientation) -> np.ndarray:
        """Lift an object that found no free place in its box straight above every other body (it falls
        onto them): Kubric gives up on such a scene (paper index 579 of seed 0, 1 in 2000 draws); lifting
        changes only the scenes that failed so, and draws nothing from the generator."""
        self.client.resetBasePositionAndOrientation(body, position.tolist(), orientation)
        top = max([0.0] + [self.client.getAABB(b)[1][2] for b in self.bodies if b != body])
        lifted = position + np.array([0.0, 0.0, top - self.client.getAABB(body)[0][2] + STACK_GAP])
        self.client.resetBasePositionAndOrientation(body, lifted.tolist(), orientation)
        if self.overlaps(body):  # nothing is above `top`: this would be a PyBullet bug
            raise SimulationError(f"no overlap-free place for object {obj.index} ('{obj.asset_id}'), even "
                                  "above the others; the sample can be retried")
        return lifted

    def step(self, count: int) -> None:
        for _ in range(count):
            self.client.stepSimulation()

    def check(self, stage: str) -> float:
        """Fastest body's speed; an explosion (too fast, NaN, fell through the floor) is a SimulationError."""
        fastest = 0.0
        for body in self.bodies:
            linear, _ = self.client.getBaseVelocity(body)
            position = self.client.getBasePositionAndOrientation(body)[0]
            speed = float(np.linalg.norm(linear))
            if not np.isfinite(speed) or not np.all(np.isfinite(position)) or speed > self.physics.max_speed:
                raise SimulationError(f"physics exploded while {stage} (speed {speed:.1f} m/s > "
                                      f"physics.max_speed {self.physics.max_speed}); the sample can be retried")
            if position[2] < FLOOR_DEPTH_LIMIT:
                raise SimulationError(f"an object fell through the floor while {stage}; the sample can be retried")
            fastest = max(fastest, speed)
        return fastest

    def state(self) -> tuple[np.ndarray, np.ndarray]:
        """Positions [K,3] and quaternions (w, x, y, z) [K,4] of every body now."""
        positions, quaternions = np.empty((len(self.bodies), 3)), np.empty((len(self.bodies), 4))
        for k, body in enumerate(self.bodies):
            position, (x, y, z, w) = self.client.getBasePositionAndOrientation(body)
            positions[k], quaternions[k] = position, (w, x, y, z)
        return positions, quaternions

    def hold_still(self, body: int) -> None:
        """Stop a body and make it immovable (mass 0) while it keeps colliding with the others."""
        self.client.resetBaseVelocity(body, [0.0, 0.0, 0.0], [0.0, 0.0, 0.0])
        self.client.changeDynamics(body, -1, mass=0.0)

    def close(self) -> None:
        self.client.disconnect()


def _settle(world: _World, physics: PhysicsConfig) -> tuple[float, float, float]:
    """Kubric's fixed settle of `settle_seconds`, extended (up to `settle_max_seconds`) while anything moves.

    The extension matters: Kubric's 100 frames were 4.2 s at 24 fps, and an object dropped from 10 m needs
    1.4 s just to land. With rest_speed 0 the settle is exactly `settle_seconds`. Returns the fastest speed
    seen, the settle's length in seconds and the speed at its end.
    """
    check = max(1, steps_for(REST_CHECK_S, physics.step_hz))
    minimum, maximum = steps_for(physics.settle_seconds, physics.step_hz), steps_for(physics.settle_max_seconds,
                                                                                  physics.step_hz)
    fastest, steps, speed = 0.0, 0, np.inf
    while steps < minimum or (speed >= physics.rest_speed > 0 and steps < maximum):
        count = min(check, minimum - steps) if steps < minimum else check
        world.step(count)
        steps += count
        speed = world.check("settling static objects")
        fastest = max(fastest, speed)
    return fastest, steps / physics.step_hz, (0.0 if steps == 0 else speed)


def _run(world: _World, spec: SceneSpec, cfg: Config,
         rng: np.random.Generator) -> tuple[np.ndarray, CameraSpec, dict]:
    physics = cfg.physics
    statics = [o for o in spec.objects if not o.is_dynamic]
    dynamics = [o for o in spec.objects if o.is_dynamic]
    if [o.index for o in statics + dynamics] != [o.index for o in spec.objects]:
        raise InputError("scene lists a dynamic object before a static one; build it with sample_scene")
    moved = 0
    for obj in statics:
        body = world.add(obj, physics.settle_friction, physics.settle_restitution)
        moved += not np.array_equal(world.place(body, obj, rng, cfg), obj.position)
    fastest, settle_seconds, settle_speed = _settle(world, physics)
    for body in world.bodies:
        world.client.changeDynamics(body, -1, lateralFriction=physics.object_friction,
                                    restitution=physics.object_restitution)
        world.hold_still(body)
    for obj in dynamics:
        body = world.add(obj, obj.material.friction, obj.material.restitution)
        position = world.place(body, obj, rng, cfg)
        moved += not np.array_equal(position, obj.position)
        # keep the random part of the inward throw when the spawn point had to move
        velocity = np.asarray(obj.velocity) + np.array([*(np.asarray(obj.position[:2]) - position[:2]), 0.0])
        world.client.resetBaseVelocity(body, velocity.tolist(), [0.0, 0.0, 0.0])
    steps = frame_steps(spec.num_frames, spec.fps, physics.step_hz, steps_for(PREROLL_S, physics.step_hz))
    states = [world.state()]
    for _ in range(int(np.ceil(steps.max() - 1e-9))):
        world.step(1)
        fastest = max(fastest, world.check("simulating the video"))
        states.append(world.state())
    positions = np.stack([p for p, _ in states], axis=1)
    quaternions = np.stack([q for _, q in states], axis=1)
    poses = poses_at(positions, quaternions, steps)
    camera, clearance, redraws = clear_camera(world.client, world.bodies, poses, spec.camera, spec.num_frames,
                                              cfg, rng)
    return poses, camera, {"step_hz": physics.step_hz, "settle_seconds": settle_seconds,
                           "settle_speed": settle_speed, "respawned_objects": int(moved), "max_speed": fastest,
                           "camera_clearance": clearance, "camera_redraws": redraws}


def simulate(spec: SceneSpec, cfg: Config, rng: np.random.Generator) -> Trajectories:
    """Poses of every object (spec order) and of the camera for frames -1..T, plus K.

    The camera is the scene's, or a redraw that keeps `scene.camera.min_clearance` (`scene.clearance`):
    `Trajectories.camera`. `rng`: the simulate generator the chain hands out for the spec's (seed, index)."""
    world = _World(cfg, time_step=1.0 / cfg.physics.step_hz)
    try:
        object_poses, camera, extra = _run(world, spec, cfg, rng)
    finally:
        world.close()
    return Trajectories(object_poses=object_poses, camera_poses=camera_poses(camera, spec.num_frames),
                        intrinsics=intrinsics(camera), extra=extra, camera=camera)
