"""The render stage's part of the sample file: `frames/*`, `camera/*`, `objects/*` and their attrs.

Frame datasets are created up front (one chunk per frame) and filled one frame at a time, so a video is
never held in memory.
"""

from __future__ import annotations

import h5py
import numpy as np

from eventkubric.conventions import frame_timestamps
from eventkubric.dataset import h5io
from eventkubric.errors import InputError
from eventkubric.scene.spec import SceneSpec, Trajectories

# name -> (per-frame shape given (H, W), dtype, fill value)
FRAME_LAYOUT = {
    "rgb": (lambda h, w: (h, w, 3), np.uint8, 0),
    "radiance": (lambda h, w: (h, w, 3), np.float16, 0),
    "depth": (lambda h, w: (h, w), np.float32, np.inf),
    "segmentation": (lambda h, w: (h, w), np.uint16, 0),
    "normals": (lambda h, w: (h, w, 3), np.float16, 0),
    "object_coordinates": (lambda h, w: (h, w, 3), np.float16, 0),
    "forward_flow": (lambda h, w: (h, w, 2), np.float32, 0),
    "backward_flow": (lambda h, w: (h, w, 2), np.float32, 0),
}


class FrameWriter:
    """Creates the render groups of an open, writable h5py.File and stores frames as they come."""

    def __init__(self, h5file: h5py.File, spec: SceneSpec, traj: Trajectories, compression_level: int):
        for group in ("frames", "camera", "objects"):
            if group in h5file:
                raise InputError(f"'{h5file.filename}' already has a '{group}' group; write into a new file")
        T, H, W = spec.num_frames, spec.camera.height, spec.camera.width
        frames = h5file.create_group("frames")
        frames.create_dataset("timestamps", data=frame_timestamps(T, spec.fps))
        self.datasets = {name: h5io.frame_dataset(frames, name, T, shape(H, W), dtype, compression_level, fill)
                         for name, (shape, dtype, fill) in FRAME_LAYOUT.items()}
        object_poses, camera_poses = traj.rendered()
        camera = h5file.create_group("camera")
        camera.create_dataset("K", data=np.asarray(traj.intrinsics, dtype=np.float64))
        camera.create_dataset("poses", data=np.asarray(camera_poses, dtype=np.float64))
        objects = h5file.create_group("objects")
        objects.create_dataset("asset_id", data=[o.asset_id for o in spec.objects],
                               dtype=h5py.string_dtype())
        objects.create_dataset("poses", data=np.asarray(object_poses, dtype=np.float64).reshape(-1, T, 4, 4),
                               **h5io.compression(compression_level))
        objects.create_dataset("is_dynamic", data=np.array([o.is_dynamic for o in spec.objects], dtype=bool))
        objects.create_dataset("scale", data=np.array([o.scale for o in spec.objects], dtype=np.float32))
        h5file.attrs.update({"fps": float(spec.fps), "num_frames": T, "width": W, "height": H,
                             "camera_motion": spec.camera.motion})

    def write(self, k: int, arrays: dict[str, np.ndarray]) -> None:
        """Store every contract pass of frame k."""
        missing = set(FRAME_LAYOUT) - set(arrays)
        if missing:
            raise InputError(f"frame {k} lacks passes {sorted(missing)}")
        for name, dataset in self.datasets.items():
            dataset[k] = arrays[name]
