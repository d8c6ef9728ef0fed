"""Tiny contract-conforming sample files written with h5py, so dataset tools are tested without Blender.

The scene: a bright square (object 1) moving right by `speed` px per frame over a dark static background,
seen by a fixed camera. Tracks and events are placed by hand from that motion, so tests can predict them.
"""

from __future__ import annotations

from pathlib import Path

import h5py
import numpy as np
import pytest

from eventkubric import __version__
from eventkubric.config.settings import load_config
from eventkubric.contract.h5io import compression, frame_dataset
from eventkubric.contract.layout import SAMPLES_DIR, sample_path
from eventkubric.dataset.manifest import split_of, write_manifest

SIDE = 6
SQUARE_RGB = (230, 120, 10)
BACKGROUND_RGB = (20, 30, 40)
TOP = 24 // 2 - SIDE // 2  # square rows TOP..TOP+SIDE-1 at the default height


def square_left(frame: int, speed: int) -> int:
    return 2 + frame * speed


def write_synthetic_sample(path: Path, index: int = 0, frames: int = 6, height: int = 24, width: int = 32,
                           speed: int = 3, split: str = "train", annotations: list[str] | None = None,
                           fps: float = 48.0) -> Path:
    """Write one sample in format 1 (x, y, t, p columns, float annotations; `pack` turns it into the
    current format); returns its path. Events: +1 where the square arrives, -1 where it leaves."""
    cfg = load_config("smoke")
    if annotations is not None:
        cfg.output.annotations = list(annotations)
    stamps = np.round(np.arange(frames) * 1e6 / fps).astype(np.int64)
    top = height // 2 - SIDE // 2
    masks = np.zeros((frames, height, width), dtype=bool)
    for k in range(frames):
        masks[k, top:top + SIDE, square_left(k, speed):square_left(k, speed) + SIDE] = True
    path.parent.mkdir(parents=True, exist_ok=True)
    with h5py.File(path, "w") as h5:
        h5.attrs.update(format_version=1, eventkubric_version=__version__, index=index, seed=0,
                        split=split, config=cfg.to_json(), fps=fps, num_frames=frames, width=width,
                        height=height, camera_motion="linear", contrast_threshold_pos=0.2,
                        contrast_threshold_neg=0.25)
        fr = h5.create_group("frames")
        fr.create_dataset("timestamps", data=stamps)
        rgb = frame_dataset(fr, "rgb", frames, (height, width, 3), np.uint8)
        kept = {name: frame_dataset(fr, name, frames, shape, dtype) for name, shape, dtype in (
            ("radiance", (height, width, 3), np.float16), ("depth", (height, width), np.float32),
            ("segmentation", (height, width), np.uint16), ("normals", (height, width, 3), np.float16),
            ("object_coordinates", (height, width, 3), np.float16),
            ("forward_flow", (height, width, 2), np.float32), ("backward_flow", (height, width, 2), np.float32),
        ) if name in cfg.output.annotations}
        for k in range(frames):
            m = masks[k]
            rgb[k] = np.where(m[..., None], SQUARE_RGB, BACKGROUND_RGB).astype(np.uint8)
            values = {"radiance": np.where(m[..., None], 0.8, 0.01), "depth": np.where(m, 9.0, 10.0),
                      "segmentation": m.astype(np.uint16), "normals": np.broadcast_to((0, 0, 1), m.shape + (3,)),
                      "object_coordinates": np.where(m[..., None], 0.5, 0.0),
                      "forward_flow": np.where(m[..., None], (speed, 0), 0),
                      "backward_flow": np.where(m[..., None], (-speed, 0), 0)}
            for name, data in kept.items():
                data[k] = values[name]
        ev = h5.create_group("events")
        xs, ys, ts, ps = [], [], [], []
        for k in range(1, frames):
            for polarity, changed in ((1, masks[k] & ~masks[k - 1]), (-1, masks[k - 1] & ~masks[k])):
                yy, xx = np.nonzero(changed)
                xs.append(xx), ys.append(yy), ps.append(np.full(len(xx), polarity))
                ts.append(np.full(len(xx), (stamps[k - 1] + stamps[k]) // 2))
        t = np.concatenate(ts)
        order = np.lexsort((np.concatenate(ys) * width + np.concatenate(xs), t))  # by (t, pixel), as ESIM
        for name, values, dtype in (("x", xs, np.uint16), ("y", ys, np.uint16), ("t", ts, np.int64),
                                    ("p", ps, np.int8)):
            ev.create_dataset(name, data=np.concatenate(values)[order].astype(dtype), **compression())
        t = t[order]
        ms = np.arange(int(t[-1]) // 1000 + 2) * 1000
        ev.create_dataset("ms_to_idx", data=np.searchsorted(t, ms, side="left").astype(np.uint64))
        tr = h5.create_group("tracks")
        # Track 0..3: corners of the square (object 1), queried at frame 0. Track 4: background point at the
        # square's path, visible until the square covers it.
        offsets = np.array([(0, 0), (SIDE - 1, 0), (0, SIDE - 1), (SIDE - 1, SIDE - 1)], dtype=np.float32)
        pts = np.zeros((5, frames, 2), dtype=np.float32)
        vis = np.ones((5, frames), dtype=bool)
        for k in range(frames):
            pts[:4, k] = offsets + (square_left(k, speed), top)
        bg = np.array((square_left(frames - 1, speed) + 1, top + 1), dtype=np.float32)
        pts[4] = bg
        vis[4] = ~masks[:, int(bg[1]), int(bg[0])]
        tr.create_dataset("points", data=pts)
        tr.create_dataset("visible", data=vis)
        tr.create_dataset("queries", data=np.column_stack([np.zeros(5), pts[:, 0]]).astype(np.float32))
        tr.create_dataset("segment", data=np.array([1, 1, 1, 1, 0], dtype=np.uint16))
        cam = h5.create_group("camera")
        cam.create_dataset("K", data=np.array([[40.0, 0, (width - 1) / 2], [0, 40.0, (height - 1) / 2],
                                               [0, 0, 1]]))
        cam.create_dataset("poses", data=np.tile(np.eye(4), (frames, 1, 1)))
        obj = h5.create_group("objects")
        obj.create_dataset("asset_id", data=np.array(["primitive/cube"], dtype=h5py.string_dtype()))
        obj.create_dataset("poses", data=np.tile(np.eye(4), (1, frames, 1, 1)))
        obj.create_dataset("is_dynamic", data=np.array([True]))
        obj.create_dataset("scale", data=np.array([1.0], dtype=np.float32))
    return path


def write_synthetic_dataset(root: Path, num_samples: int = 4, **kwargs) -> Path:
    """A dataset folder as eventkubric-gen leaves it: samples with their splits, dataset.json, splits/."""
    cfg = load_config("smoke")
    (root / SAMPLES_DIR).mkdir(parents=True, exist_ok=True)
    for index in range(num_samples):
        split = split_of(index, cfg.dataset.seed, cfg.dataset.split_fractions)
        write_synthetic_sample(sample_path(root, index), index=index, split=split, **kwargs)
    write_manifest(root, cfg, num_samples)
    return root


@pytest.fixture
def synthetic_sample(tmp_path):
    return write_synthetic_sample(tmp_path / "sample_000000.h5")


@pytest.fixture
def synthetic_dataset(tmp_path):
    return write_synthetic_dataset(tmp_path / "ds")


@pytest.fixture
def sample_writer():
    """The writer itself, for tests that need non-default samples (conftest is not importable here)."""
    return write_synthetic_sample


def to_current_format(path: Path) -> Path:
    """Re-pack a format 1 sample in place into the current format (what gen's pack stage writes)."""
    import json
    import os

    from eventkubric.dataset.pack import pack

    packed = path.with_name(path.name + ".packed")
    with h5py.File(path, "r") as work:
        kept = json.loads(work.attrs["config"])["output"]["annotations"]
        drop = [f"frames/{name}" for name in ("radiance", "depth", "segmentation", "normals",
                                              "object_coordinates", "forward_flow", "backward_flow")
                if name not in kept]
        pack(work, packed, drop, {})
    os.replace(packed, path)
    return path


@pytest.fixture
def current_format_dataset(tmp_path):
    """The synthetic dataset with every sample in the current format."""
    root = write_synthetic_dataset(tmp_path / "ds2")
    for index in range(4):
        to_current_format(sample_path(root, index))
    return root
