"""Pinhole geometry in the contract's conventions: OpenCV camera axes, pixel centres at integer coordinates.

Everything is vectorised over points (and frames); poses are float64 4x4 matrices.
"""

from __future__ import annotations

import numpy as np

MIN_DEPTH = 1e-6  # metres; points nearer to (or behind) the image plane count as behind the camera


def pixel_rays(intrinsics: np.ndarray, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Unit viewing directions [N,3] in camera coordinates through pixel positions (x, y)."""
    pixels = np.stack([x, y, np.ones_like(x)], axis=-1).astype(np.float64)
    rays = pixels @ np.linalg.inv(intrinsics).T
    return rays / np.linalg.norm(rays, axis=-1, keepdims=True)


def unproject(intrinsics: np.ndarray, camera_to_world: np.ndarray, x: np.ndarray, y: np.ndarray,
              distance: np.ndarray) -> np.ndarray:
    """World points [N,3] at Euclidean `distance` from the camera centre along the rays through (x, y).

    `camera_to_world` is [N,4,4] (each point's own camera pose) or [4,4].
    """
    cam_points = pixel_rays(intrinsics, x, y) * np.asarray(distance, dtype=np.float64)[:, None]
    poses = np.broadcast_to(camera_to_world, (len(cam_points), 4, 4))
    return np.einsum("nij,nj->ni", poses[:, :3, :3], cam_points) + poses[:, :3, 3]


def world_to_camera(camera_to_world: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Points [N,T,3] in world coordinates to each frame's camera coordinates; `camera_to_world` [T,4,4]."""
    world_to_cam = np.linalg.inv(camera_to_world)
    return np.einsum("tij,ntj->nti", world_to_cam[:, :3, :3], points) + world_to_cam[None, :, :3, 3]


def project(intrinsics: np.ndarray, cam_points: np.ndarray) -> np.ndarray:
    """Pixel positions [...,2] of camera-space points [...,3].

    Points at or behind the image plane get the projection with z clamped to MIN_DEPTH: finite, but only
    meaningful together with the "behind the camera" occlusion flag.
    """
    z = np.maximum(cam_points[..., 2], MIN_DEPTH)
    x = intrinsics[0, 0] * cam_points[..., 0] / z + intrinsics[0, 1] * cam_points[..., 1] / z + intrinsics[0, 2]
    y = intrinsics[1, 1] * cam_points[..., 1] / z + intrinsics[1, 2]
    return np.stack([x, y], axis=-1)


def rigid_follow(object_poses: np.ndarray, points: np.ndarray, normals: np.ndarray, query_frames: np.ndarray,
                 segments: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Carry world points/normals [N,3] seen at `query_frames` along their segment's pose to every frame.

    Segment k rides on `object_poses[k-1]` ([K,T,4,4] world-from-object); segment 0 (background) is the
    world and stays put. Normals use the inverse transpose of the linear part, so they stay correct even if
    a pose carries scale. Returns points and unit normals [N,T,3].
    """
    num_frames = object_poses.shape[1]
    out_points = np.repeat(points[:, None, :], num_frames, axis=1)
    out_normals = np.repeat(normals[:, None, :], num_frames, axis=1)
    for segment in np.unique(segments):
        if segment == 0:
            continue
        rows = np.flatnonzero(segments == segment)
        poses = object_poses[segment - 1]  # [T,4,4]
        at_query = poses[query_frames[rows]]  # [n,4,4]
        local = np.einsum("nij,nj->ni", np.linalg.inv(at_query[:, :3, :3]), points[rows] - at_query[:, :3, 3])
        out_points[rows] = np.einsum("tij,nj->nti", poses[:, :3, :3], local) + poses[None, :, :3, 3]
        local_normals = np.einsum("nji,nj->ni", at_query[:, :3, :3], normals[rows])
        normal_maps = np.linalg.inv(poses[:, :3, :3]).transpose(0, 2, 1)  # [T,3,3] inverse transpose
        out_normals[rows] = np.einsum("tij,nj->nti", normal_maps, local_normals)
    norm = np.linalg.norm(out_normals, axis=-1, keepdims=True)
    return out_points, out_normals / np.maximum(norm, 1e-12)
