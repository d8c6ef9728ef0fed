"""PyBullet stage: overlap-free spawning, settling, inward throws, poses for frames -1..T, determinism."""

import dataclasses
import itertools
import multiprocessing
from concurrent.futures import ProcessPoolExecutor

import numpy as np
import pybullet
import pytest
from pybullet_utils.bullet_client import BulletClient

from eventkubric.config.settings import load_config
from eventkubric.errors import AssetError, InputError, SimulationError
from eventkubric.scene import camera_poses, intrinsics
from tests.helpers.stages import sample_scene, simulate

from .conftest import transformed_vertices


def _user_config(folder, *extra):
    return load_config("smoke", overrides=['scene.asset_sources=["user"]',
                                           f'scene.user_asset_dirs=["{folder}"]', *extra])


def _closest_distances(spec, poses):
    """Signed closest distances between every pair of bodies (and the floor), rebuilt in a fresh world."""
    client = BulletClient(connection_mode=pybullet.DIRECT)
    try:
        floor = client.createMultiBody(0.0, client.createCollisionShape(pybullet.GEOM_PLANE))
        bodies = []
        for obj, pose in zip(spec.objects, poses):
            shape = client.createCollisionShape(pybullet.GEOM_MESH, fileName=obj.collision_path,
                                                meshScale=[obj.scale] * 3)
            w, x, y, z = _quaternion(pose[:3, :3])
            bodies.append(client.createMultiBody(0.0, shape, basePosition=pose[:3, 3].tolist(),
                                                 baseOrientation=[x, y, z, w]))
        out = []
        for a, b in itertools.combinations([floor] + bodies, 2):
            points = client.getClosestPoints(a, b, 0.05)
            out.append(min((p[8] for p in points), default=np.inf))
        return np.array(out)
    finally:
        client.disconnect()


def _quaternion(R):
    w = np.sqrt(max(1e-12, 1 + np.trace(R))) / 2
    return w, (R[2, 1] - R[1, 2]) / (4 * w), (R[0, 2] - R[2, 0]) / (4 * w), (R[1, 0] - R[0, 1]) / (4 * w)


def test_trajectory_shapes_and_camera(smoke_config):
    spec = sample_scene(smoke_config, 0, 0)
    traj = simulate(spec, smoke_config)
    T, K = spec.num_frames, len(spec.objects)
    assert traj.object_poses.shape == (K, T + 2, 4, 4) and traj.object_poses.dtype == np.float64
    assert np.allclose(traj.object_poses[..., 3, :], [0, 0, 0, 1])
    rotations = traj.object_poses[..., :3, :3]
    assert np.allclose(np.einsum("...ji,...jk->...ik", rotations, rotations), np.eye(3), atol=1e-9)
    assert np.array_equal(traj.camera_poses, camera_poses(spec.camera, T))
    assert np.array_equal(traj.intrinsics, intrinsics(spec.camera))
    objects, cameras = traj.rendered()
    assert objects.shape == (K, T, 4, 4) and cameras.shape == (T, 4, 4)
    assert traj.extra["step_hz"] == 240.0


def test_poses_are_bit_identical_for_the_same_seed(smoke_config):
    first = simulate(sample_scene(smoke_config, 0, 0), smoke_config).object_poses
    again = simulate(sample_scene(smoke_config, 0, 0), smoke_config).object_poses
    other = simulate(sample_scene(smoke_config, 1, 0), smoke_config).object_poses
    assert np.array_equal(first, again)
    assert first.shape != other.shape or not np.allclose(first, other)


def test_spawned_objects_do_not_interpenetrate(solids_folder):
    """Without settling, frame -1 is the spawn state: nothing may touch (crowded box, so respawns happen)."""
    cfg = _user_config(solids_folder, "scene.static_objects=[8, 8]", "scene.dynamic_objects=[2, 2]",
                       "physics.settle_seconds=0", "physics.rest_speed=0",
                       "scene.static_spawn_min=[-3.0, -3.0, 0.0]", "scene.static_spawn_max=[3.0, 3.0, 4.0]",
                       "scene.dynamic_spawn_min=[-3.0, -3.0, 1.0]", "scene.dynamic_spawn_max=[3.0, 3.0, 4.0]",
                       "scene.object_scale=[0.5, 1.2]")
    respawned = 0
    for index in range(3):
        spec = sample_scene(cfg, 0, index)
        traj = simulate(spec, cfg)
        respawned += traj.extra["respawned_objects"]
        assert np.all(_closest_distances(spec, traj.object_poses[:, 0]) > 0.0)
    assert respawned > 0  # the crowded box did force resampling


def test_settled_objects_do_not_interpenetrate(smoke_config):
    for index in range(3):
        spec = sample_scene(smoke_config, 5, index)
        traj = simulate(spec, smoke_config)
        for row in (0, traj.object_poses.shape[1] - 1):
            assert np.all(_closest_distances(spec, traj.object_poses[:, row]) > -0.02)


def test_settled_static_objects_rest_on_the_floor_and_stay_still(solids_folder):
    """The render mesh under the recorded pose touches the floor: pose, scale and centre of mass agree."""
    cfg = _user_config(solids_folder, "scene.static_objects=[1, 1]", "scene.dynamic_objects=[0, 0]",
                       "physics.settle_seconds=3.0", "scene.static_spawn_max=[7.0, 7.0, 3.0]")
    assets = set()
    for index in range(6):
        spec = sample_scene(cfg, 1, index)
        traj = simulate(spec, cfg)
        obj = spec.objects[0]
        assets.add(obj.asset_id)
        for row in range(traj.object_poses.shape[1]):
            lowest = transformed_vertices(obj.mesh_path, obj.scale, traj.object_poses[0, row])[:, 2].min()
            assert -0.01 < lowest < 0.01, (obj.asset_id, row, lowest)
        if obj.asset_id.endswith("cube.obj"):  # (a cone on its side may roll about its apex, as in Kubric)
            motion = np.abs(traj.object_poses[0, -1] - traj.object_poses[0, 0]).max()
            assert motion < 1e-4, (obj.asset_id, motion)
    assert len(assets) == 2  # both the cube and the cone were tested


def test_dynamic_objects_are_thrown_with_their_inward_velocity(solids_folder):
    cfg = _user_config(solids_folder, "scene.static_objects=[0, 0]", "scene.dynamic_objects=[2, 2]")
    radial = []
    for index in range(8):
        spec = sample_scene(cfg, 3, index)
        traj = simulate(spec, cfg)
        dt = 1.0 / spec.fps
        for obj, poses in zip(spec.objects, traj.object_poses):
            start = poses[0, :3, 3]
            expected = np.array(obj.velocity[:2]) + np.array(obj.position[:2]) - start[:2]
            measured = (poses[1, :3, 3] - start)[:2] / dt
            assert np.allclose(measured, expected, atol=1e-6)
            vertical = (poses[1, 2, 3] - start[2]) / dt
            n = round(traj.extra["step_hz"] / spec.fps)  # free fall from rest, semi-implicit Euler, n steps
            assert vertical == pytest.approx(cfg.physics.gravity * dt * (n + 1) / (2 * n), rel=1e-6)
            radial.append(np.dot(measured, start[:2]) / np.linalg.norm(start[:2]))
    assert np.mean(radial) < 0


def test_an_object_with_no_free_place_in_its_box_is_stacked_above_the_others(cube_folder):
    """Kubric gives up on such a scene; here every draw completes (paper index 579 of seed 0 was one):
    the cubes, all drawn at one point, are stacked and fall off each other onto the floor."""
    cfg = _user_config(cube_folder, "scene.static_objects=[3, 3]", "scene.dynamic_objects=[0, 0]",
                       "scene.static_spawn_min=[0.0, 0.0, 0.0]", "scene.static_spawn_max=[0.0, 0.0, 0.0]",
                       "scene.spawn_tries=5")
    traj = simulate(sample_scene(cfg, 0, 0), cfg)
    assert traj.extra["respawned_objects"] == 3  # the first, centred at z = 0, overlapped the floor
    assert np.all(np.isfinite(traj.object_poses)) and np.all(traj.object_poses[:, :, 2, 3] > 0.0)


def test_explosion_raises_simulation_error(cube_folder):
    cfg = _user_config(cube_folder, "physics.max_speed=0.5")
    with pytest.raises(SimulationError, match="exploded"):
        simulate(sample_scene(cfg, 0, 0), cfg)


def test_dynamic_before_static_is_rejected(cube_folder):
    cfg = _user_config(cube_folder)
    spec = sample_scene(cfg, 0, 0)
    spec.objects.reverse()
    with pytest.raises(InputError, match="dynamic object before a static one"):
        simulate(spec, cfg)


def test_missing_collision_file_is_an_asset_error(cube_folder, tmp_path):
    cfg = _user_config(cube_folder)
    spec = sample_scene(cfg, 0, 0)
    spec.objects[0] = dataclasses.replace(spec.objects[0], collision_path=str(tmp_path / "lost.obj"))
    with pytest.raises(AssetError, match="lost.obj"):
        simulate(spec, cfg)


def test_simulation_in_a_worker_process_matches_in_process(smoke_config):
    """One PyBullet client per call: a spawned worker gives the same poses, bit for bit."""
    specs = [sample_scene(smoke_config, 0, i) for i in range(2)]
    local = [simulate(spec, smoke_config).object_poses for spec in specs]
    with ProcessPoolExecutor(max_workers=1, mp_context=multiprocessing.get_context("spawn")) as pool:
        remote = [t.object_poses for t in pool.map(simulate, specs, [smoke_config] * 2)]
    assert all(np.array_equal(a, b) for a, b in zip(local, remote))


def test_settling_lasts_until_dropped_objects_rest(cube_folder):
    """Smoke settles only 0.4 s: cubes dropped from up to 10 m land only thanks to the extension."""
    fixed = _user_config(cube_folder, "scene.dynamic_objects=[0, 0]", "physics.rest_speed=0")
    adaptive = _user_config(cube_folder, "scene.dynamic_objects=[0, 0]")
    speeds_fixed, speeds_adaptive = [], []
    for index in range(3):
        spec = sample_scene(fixed, 2, index)
        short, full = simulate(spec, fixed), simulate(spec, adaptive)
        assert short.extra["settle_seconds"] == pytest.approx(fixed.physics.settle_seconds)
        assert fixed.physics.settle_seconds < full.extra["settle_seconds"] <= fixed.physics.settle_max_seconds
        speeds_fixed.append(short.extra["settle_speed"])
        speeds_adaptive.append(full.extra["settle_speed"])
    assert max(speeds_fixed) > 1.0  # still falling when a fixed settle ends
    assert max(speeds_adaptive) < adaptive.physics.rest_speed
