"""Cross-checks between independently produced outputs: images, flows, depth, poses, ids, coordinates.

Depth, flow, segmentation and object coordinates come from different Cycles passes; camera and object
poses come from the hand-made trajectories. If any conversion (planar vs Euclidean depth, flow signs,
OpenCV vs Blender axes, pixel-centre convention, keyframe frame offsets) were wrong, these would disagree.
"""

from __future__ import annotations

import h5py
import hdf5plugin  # noqa: F401
import numpy as np
import pytest
import trimesh
from scipy.ndimage import map_coordinates


@pytest.fixture(scope="module")
def sample(rendered):
    path, _, _ = rendered
    with h5py.File(path, "r") as f:
        return {name: f[name][:] for name in ("frames/rgb", "frames/radiance", "frames/depth",
                                               "frames/segmentation", "frames/object_coordinates",
                                               "frames/normals", "frames/forward_flow",
                                               "frames/backward_flow", "camera/K", "camera/poses",
                                               "objects/poses")}


def pixel_grid(h: int, w: int) -> np.ndarray:
    u, v = np.meshgrid(np.arange(w, dtype=np.float64), np.arange(h, dtype=np.float64))
    return np.stack([u, v], axis=-1)


def unproject(depth: np.ndarray, K: np.ndarray, cam_to_world: np.ndarray) -> np.ndarray:
    """World points [H, W, 3] of every pixel from Euclidean depth (pixel centres at integers)."""
    uv = pixel_grid(*depth.shape)
    rays = np.concatenate([uv, np.ones_like(uv[..., :1])], axis=-1) @ np.linalg.inv(K).T
    rays /= np.linalg.norm(rays, axis=-1, keepdims=True)
    camera_points = rays * depth[..., None]
    return camera_points @ cam_to_world[:3, :3].T + cam_to_world[:3, 3]


def project(points: np.ndarray, K: np.ndarray, cam_to_world: np.ndarray) -> np.ndarray:
    world_to_cam = np.linalg.inv(cam_to_world)
    camera_points = points @ world_to_cam[:3, :3].T + world_to_cam[:3, 3]
    pixels = camera_points @ K.T
    return pixels[..., :2] / pixels[..., 2:3]


def sample_bilinear(image: np.ndarray, xy: np.ndarray) -> np.ndarray:
    """image [H, W, C] at float positions xy [..., 2] (x, y)."""
    coords = [xy[..., 1], xy[..., 0]]
    return np.stack([map_coordinates(image[..., c].astype(np.float64), coords, order=1, mode="nearest")
                     for c in range(image.shape[-1])], axis=-1)


def inside(xy: np.ndarray, h: int, w: int, margin: float = 1.0) -> np.ndarray:
    return ((xy[..., 0] >= margin) & (xy[..., 0] <= w - 1 - margin)
            & (xy[..., 1] >= margin) & (xy[..., 1] <= h - 1 - margin))


def test_warping_with_backward_flow_reproduces_previous_frame(sample):
    """(a) frame t+1 pulled back along its backward flow looks like frame t, far better than unwarped."""
    image = sample["frames/radiance"].astype(np.float64)
    backward, segmentation = sample["frames/backward_flow"], sample["frames/segmentation"]
    T, H, W = segmentation.shape
    warped_errors, unwarped_errors = [], []
    for t in range(T - 1):
        target = pixel_grid(H, W) + backward[t + 1]  # where each pixel of t+1 was at frame t
        ok = inside(target, H, W)
        # a pixel of t+1 must see the same segment at t (not a disoccluded one)
        seg_then = segmentation[t][np.clip(np.rint(target[..., 1]).astype(int), 0, H - 1),
                                   np.clip(np.rint(target[..., 0]).astype(int), 0, W - 1)]
        ok &= seg_then == segmentation[t + 1]
        pulled = sample_bilinear(image[t], target)
        warped_errors.append(np.abs(pulled - image[t + 1])[ok].mean())
        unwarped_errors.append(np.abs(image[t] - image[t + 1])[ok].mean())
    assert np.mean(unwarped_errors) > 3.0 * np.mean(warped_errors), (warped_errors, unwarped_errors)


def test_forward_flow_matches_reprojected_static_background(sample):
    """(b) a background pixel unprojected with depth and pose lands in t+1 where forward flow says."""
    K, poses = sample["camera/K"], sample["camera/poses"]
    depth, segmentation, forward = sample["frames/depth"], sample["frames/segmentation"], sample["frames/forward_flow"]
    T, H, W = depth.shape
    for t in range(T - 1):
        points = unproject(depth[t], K, poses[t])
        moved = project(points, K, poses[t + 1]) - pixel_grid(H, W)
        background = segmentation[t] == 0
        error = np.linalg.norm(moved - forward[t], axis=-1)[background]
        assert np.median(np.linalg.norm(forward[t], axis=-1)[background]) > 1.0, "camera must move"
        assert np.median(error) < 0.1, (t, np.median(error))
        assert error.max() < 0.01, "every background pixel, borders included: flow is never blended"


def test_flows_follow_the_moving_object_pose(sample):
    """Both flows of the dynamic box agree with its keyframed pose and the camera motion."""
    K, cams, objs = sample["camera/K"], sample["camera/poses"], sample["objects/poses"]
    depth, segmentation = sample["frames/depth"], sample["frames/segmentation"]
    T, H, W = depth.shape
    for t in range(1, T - 1):
        mask = segmentation[t] == 1
        assert mask.sum() > 20
        points = unproject(depth[t], K, cams[t])[mask]
        for other, flow in ((t + 1, sample["frames/forward_flow"]), (t - 1, sample["frames/backward_flow"])):
            relative = objs[0, other] @ np.linalg.inv(objs[0, t])
            moved = points @ relative[:3, :3].T + relative[:3, 3]
            predicted = project(moved, K, cams[other]) - pixel_grid(H, W)[mask]
            assert np.median(np.linalg.norm(predicted - flow[t][mask], axis=-1)) < 0.1


def test_depth_is_euclidean_and_normals_are_world_space(sample, scene_inputs):
    """Floor pixels unproject onto z = 0 (planar depth would bend them) with normal +z."""
    spec, _ = scene_inputs
    K, poses = sample["camera/K"], sample["camera/poses"]
    depth, segmentation = sample["frames/depth"], sample["frames/segmentation"]
    normals = sample["frames/normals"].astype(np.float64)
    points = unproject(depth[0], K, poses[0])
    inside_dome = np.linalg.norm(points[..., :2], axis=-1) < 0.9 * spec.environment.dome_radius
    floor = (segmentation[0] == 0) & (np.abs(points[..., 2]) < 0.05) & inside_dome
    assert floor.sum() > 0.3 * floor.size
    assert np.abs(points[..., 2][floor]).max() < 0.01
    np.testing.assert_allclose(normals[0][floor], np.broadcast_to([0.0, 0.0, 1.0], (floor.sum(), 3)), atol=2e-3)


def test_segmentation_ids_are_objects(sample):
    """(c, first half) every id in the segmentation is 0 or an object of objects/, all objects seen."""
    ids = set(np.unique(sample["frames/segmentation"]).tolist())
    assert ids == {0, 1, 2, 3}
    assert len(sample["objects/poses"]) == 3


def test_object_coordinates_fixed_on_static_object_surface(sample, scene_inputs):
    """(c) a static object's surface point keeps its coordinates between frames, which equal its
    position in the object's bounding box computed from depth, pose and the mesh file."""
    spec, _ = scene_inputs
    K, cams, objs = sample["camera/K"], sample["camera/poses"], sample["objects/poses"]
    depth, segmentation = sample["frames/depth"], sample["frames/segmentation"]
    coords = sample["frames/object_coordinates"].astype(np.float64)
    T, H, W = depth.shape
    for k in (2, 3):  # the static sphere and cylinder
        bounds = trimesh.load(spec.objects[k - 1].mesh_path, force="mesh").bounds * spec.objects[k - 1].scale
        for t in range(T - 1):
            mask = segmentation[t] == k
            points = unproject(depth[t], K, cams[t])[mask]
            local = points @ np.linalg.inv(objs[k - 1, t])[:3, :3].T + np.linalg.inv(objs[k - 1, t])[:3, 3]
            expected = (local - bounds[0]) / (bounds[1] - bounds[0])
            # every pixel, object borders included: the data pass never blends two surfaces
            assert np.abs(coords[t][mask] - expected).max() < 2e-3
            target = project(points, K, cams[t + 1])
            ok = inside(target, H, W)
            # keep points whose 2x2 neighbourhood at t+1 is entirely this object (no blending with others)
            x0, y0 = np.floor(target[:, 0]).astype(int), np.floor(target[:, 1]).astype(int)
            for dx in (0, 1):
                for dy in (0, 1):
                    ok &= segmentation[t + 1][np.clip(y0 + dy, 0, H - 1), np.clip(x0 + dx, 0, W - 1)] == k
            assert ok.sum() > 10
            later = sample_bilinear(coords[t + 1], target[ok])
            assert np.median(np.abs(later - coords[t][mask][ok])) < 0.01
