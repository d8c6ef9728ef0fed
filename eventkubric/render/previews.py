"""PNG previews of rendered frames: the sRGB image and a panel of the annotation passes beside it.

Panel order (left to right): rgb, depth (near bright), segmentation (one colour per id), normals,
object coordinates, forward flow (hue = direction, saturation = speed).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from PIL import Image


def _depth_image(depth: np.ndarray) -> np.ndarray:
    finite = np.isfinite(depth)
    out = np.zeros(depth.shape, dtype=np.float64)
    if finite.any():
        near, far = np.percentile(depth[finite], [1, 99])
        out[finite] = 1.0 - np.clip((depth[finite] - near) / max(far - near, 1e-6), 0.0, 1.0)
    return np.repeat(out[..., None], 3, axis=-1)


def _segmentation_image(segmentation: np.ndarray) -> np.ndarray:
    ids = segmentation.astype(np.int64)
    hues = np.stack([(ids * 97) % 255, (ids * 57 + 80) % 255, (ids * 23 + 160) % 255], axis=-1) / 255.0
    hues[ids == 0] = 0.0
    return hues


def _flow_image(flow: np.ndarray) -> np.ndarray:
    """Direction as hue, magnitude (relative to the frame's largest) as saturation, on white."""
    magnitude = np.linalg.norm(flow, axis=-1)
    saturation = magnitude / max(float(magnitude.max()), 1e-6)
    angle = (np.arctan2(flow[..., 1], flow[..., 0]) + np.pi) / (2 * np.pi)
    phases = angle[..., None] + np.array([0.0, 1.0 / 3.0, 2.0 / 3.0])
    hue_rgb = 0.5 + 0.5 * np.cos(2 * np.pi * phases)
    return 1.0 - saturation[..., None] * (1.0 - hue_rgb)


def passes_panel(arrays: dict[str, np.ndarray]) -> np.ndarray:
    """One uint8 image with the rgb frame and its annotation passes side by side."""
    tiles = [arrays["rgb"].astype(np.float64) / 255.0,
             _depth_image(arrays["depth"]),
             _segmentation_image(arrays["segmentation"]),
             0.5 + 0.5 * np.clip(arrays["normals"].astype(np.float64), -1.0, 1.0),
             arrays["object_coordinates"].astype(np.float64),
             _flow_image(arrays["forward_flow"].astype(np.float64))]
    return np.round(np.concatenate(tiles, axis=1) * 255.0).astype(np.uint8)


def write_previews(preview_dir: Path, k: int, arrays: dict[str, np.ndarray]) -> None:
    """frame_KKKK.png (sRGB) and passes_KKKK.png (the panel) for frame k."""
    preview_dir.mkdir(parents=True, exist_ok=True)
    Image.fromarray(arrays["rgb"]).save(preview_dir / f"frame_{k:04d}.png")
    Image.fromarray(passes_panel(arrays)).save(preview_dir / f"passes_{k:04d}.png")
