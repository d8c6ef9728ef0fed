"""Decode Cycles' multilayer EXRs into the contract's per-frame arrays.

Conversions (measured for bpy 5.0.1, see docs/render.md): `Depth.Z` is planar depth along the optical axis
(background 1e10), turned into Euclidean distance to the camera centre (inf for no surface); `Vector` holds
motion to the previous frame in (X, Y) and to the next in (Z, W) with Blender's y-up sign, giving
backward flow (X, -Y) and forward flow (-Z, W) in pixels with y down.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import OpenEXR

from eventkubric.contract.conventions import srgb8
from eventkubric.errors import RenderError
from eventkubric.render.materials import OBJECT_COORDS_AOV

BACKGROUND_DEPTH = 1e9  # Cycles writes 1e10 where a camera ray hits nothing
FLOAT16_MAX = float(np.finfo(np.float16).max)


def read_exr(path: Path) -> dict[str, np.ndarray]:
    """Every channel of a multilayer EXR keyed by its name without the view-layer prefix.

    The OpenEXR binding groups RGB(A) channels into one [H, W, C] array (e.g. 'Combined', the AOV) and
    keeps the others as [H, W] (e.g. 'Depth.Z'). Row 0 is the top of the image.
    """
    try:
        parts = OpenEXR.File(str(path)).parts
    except Exception as exc:  # the binding raises plain Exceptions for damaged files
        raise RenderError(f"EXR '{path}' written by Cycles cannot be read ({exc}); rerun the sample") from None
    channels = {}
    for part in parts:
        for name, channel in part.channels.items():
            channels[name.split(".", 1)[1] if "." in name else name] = np.asarray(channel.pixels)
    return channels


def _need(channels: dict[str, np.ndarray], names: tuple[str, ...], path: Path) -> None:
    missing = [n for n in names if n not in channels]
    if missing:
        raise RenderError(f"EXR '{path}' lacks passes {missing}; the Blender view layer was misconfigured")


def ray_lengths(K: np.ndarray, width: int, height: int) -> np.ndarray:
    """||K^-1 (u, v, 1)|| per pixel: Euclidean distance per unit of planar depth."""
    u, v = np.meshgrid(np.arange(width, dtype=np.float64), np.arange(height, dtype=np.float64))
    x = (u - K[0, 2]) / K[0, 0]
    y = (v - K[1, 2]) / K[1, 1]
    return np.sqrt(x * x + y * y + 1.0)


def beauty_frame(path: Path) -> dict[str, np.ndarray]:
    """`radiance` (f2, linear) and `rgb` (u1, sRGB of that float16 radiance, so that a sample storing
    radiance can derive its rgb on read exactly: contract.schema.RGB_DERIVED) from the beauty render."""
    channels = read_exr(path)
    _need(channels, ("Combined",), path)
    radiance = np.clip(channels["Combined"][..., :3].astype(np.float32), 0.0, FLOAT16_MAX).astype(np.float16)
    return {"radiance": radiance, "rgb": srgb8(radiance.astype(np.float32))}


def data_frame(path: Path, rays: np.ndarray) -> dict[str, np.ndarray]:
    """Depth, segmentation, normals, object coordinates and both flows from the 1-sample data render."""
    channels = read_exr(path)
    _need(channels, ("Depth.Z", "Object Index.X", "Normal.X", "Normal.Y", "Normal.Z", "Vector.X",
                     "Vector.Y", "Vector.Z", "Vector.W", OBJECT_COORDS_AOV), path)
    planar = channels["Depth.Z"].astype(np.float64)
    depth = np.where(planar < BACKGROUND_DEPTH, planar * rays, np.inf).astype(np.float32)
    segmentation = np.rint(channels["Object Index.X"]).astype(np.uint16)
    normals = np.stack([channels[f"Normal.{c}"] for c in "XYZ"], axis=-1).astype(np.float16)
    coords = np.clip(channels[OBJECT_COORDS_AOV][..., :3], 0.0, 1.0)
    coords[segmentation == 0] = 0.0
    backward = np.stack([channels["Vector.X"], -channels["Vector.Y"]], axis=-1).astype(np.float32)
    forward = np.stack([-channels["Vector.Z"], channels["Vector.W"]], axis=-1).astype(np.float32)
    return {"depth": depth, "segmentation": segmentation, "normals": normals,
            "object_coordinates": coords.astype(np.float16),
            "forward_flow": forward, "backward_flow": backward}
