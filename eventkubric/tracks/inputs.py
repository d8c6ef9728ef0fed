"""The rendered sample as the track stage reads it: checked once, then read one frame at a time.

`sample` is any mapping with the contract keys (`DEPTH.key`, `CAMERA_K.key`, ...): an open h5py.File or a
dict of numpy arrays. Frames are read on demand so a paper-size sample (512x512x96) never sits in memory.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np

from eventkubric.contract.schema import CAMERA_K, CAMERA_POSES, DEPTH, NORMALS, OBJECT_POSES, SEGMENTATION
from eventkubric.errors import InputError


def _get(sample: Mapping[str, Any], key: str) -> Any:
    try:
        return sample[key]
    except (KeyError, ValueError):
        raise InputError(f"sample has no '{key}'; the track stage needs the render stage's depth, "
                         "segmentation, normals, camera and object poses (keep those annotations)") from None


def _require_shape(key: str, shape: tuple[int, ...], expected: tuple[int | None, ...]) -> None:
    ok = len(shape) == len(expected) and all(e is None or s == e for s, e in zip(shape, expected))
    if not ok:
        want = "[" + ",".join("*" if e is None else str(e) for e in expected) + "]"
        raise InputError(f"'{key}' has shape {list(shape)}, expected {want} per the sample-file contract")


@dataclass
class TrackInputs:
    """Validated handles on one rendered sample; frame arrays stay lazy (h5py datasets or numpy)."""

    depth: Any  # [T,H,W] Euclidean distance, inf where nothing was hit
    segmentation: Any  # [T,H,W] integer ids, 0 = background, k = objects row k-1
    normals: Any  # [T,H,W,3] world-space unit normals
    intrinsics: np.ndarray  # [3,3]
    camera_poses: np.ndarray  # [T,4,4] camera-to-world, OpenCV axes
    object_poses: np.ndarray  # [K,T,4,4] world-from-object

    @property
    def num_frames(self) -> int:
        return int(self.depth.shape[0])

    @property
    def height(self) -> int:
        return int(self.depth.shape[1])

    @property
    def width(self) -> int:
        return int(self.depth.shape[2])

    @property
    def num_objects(self) -> int:
        return int(self.object_poses.shape[0])

    def frame(self, name: str, t: int) -> np.ndarray:
        """One frame of a `frames/*` pass as a numpy array."""
        return np.asarray(getattr(self, name)[t])


def read_inputs(sample: Mapping[str, Any]) -> TrackInputs:
    """Check shapes and finiteness of everything the track stage uses; raise InputError naming the key."""
    depth, segmentation, normals = (_get(sample, f.key) for f in (DEPTH, SEGMENTATION, NORMALS))
    _require_shape(DEPTH.key, tuple(depth.shape), (None, None, None))
    num_frames, height, width = depth.shape
    _require_shape(SEGMENTATION.key, tuple(segmentation.shape), (num_frames, height, width))
    _require_shape(NORMALS.key, tuple(normals.shape), (num_frames, height, width, 3))
    if not np.issubdtype(segmentation.dtype, np.integer):
        raise InputError(f"'{SEGMENTATION.key}' has dtype {segmentation.dtype}; it must hold integer ids (u2)")
    intrinsics = np.asarray(_get(sample, CAMERA_K.key), dtype=np.float64)
    _require_shape(CAMERA_K.key, intrinsics.shape, (3, 3))
    camera_poses = np.asarray(_get(sample, CAMERA_POSES.key), dtype=np.float64)
    _require_shape(CAMERA_POSES.key, camera_poses.shape, (num_frames, 4, 4))
    object_poses = np.asarray(_get(sample, OBJECT_POSES.key), dtype=np.float64)
    if object_poses.size == 0:
        object_poses = object_poses.reshape(0, num_frames, 4, 4)
    _require_shape(OBJECT_POSES.key, object_poses.shape, (None, num_frames, 4, 4))
    for key, array in ((CAMERA_K.key, intrinsics), (CAMERA_POSES.key, camera_poses),
                       (OBJECT_POSES.key, object_poses)):
        if not np.all(np.isfinite(array)):
            raise InputError(f"'{key}' holds NaN or inf; re-render the sample")
    if intrinsics[0, 0] <= 0 or intrinsics[1, 1] <= 0:
        raise InputError(f"'{CAMERA_K.key}' has non-positive focal lengths ({intrinsics[0, 0]}, "
                         f"{intrinsics[1, 1]})")
    for key, poses in ((CAMERA_POSES.key, camera_poses), (OBJECT_POSES.key, object_poses)):
        if poses.size and np.abs(np.linalg.det(poses[..., :3, :3])).min() < 1e-9:
            raise InputError(f"'{key}' holds a singular 4x4 pose; poses must be invertible rigid transforms")
    return TrackInputs(depth, segmentation, normals, intrinsics, camera_poses, object_poses)
