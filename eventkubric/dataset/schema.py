"""The sample-file contract of docs/design.md as data, so the validator and writers share one definition.

Shapes use symbols: T frames, H height, W width, E events, M milliseconds, N tracks, K objects.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from eventkubric.config import ANNOTATIONS


@dataclass(frozen=True)
class Field:
    """One dataset of the sample file: its dtype and symbolic shape."""

    dtype: str  # numpy dtype string, or "str" for variable-length strings
    shape: tuple[str | int, ...]
    optional: bool = False  # kept only when listed in output.annotations


FIELDS: dict[str, Field] = {
    "events/x": Field("u2", ("E",)),
    "events/y": Field("u2", ("E",)),
    "events/t": Field("i8", ("E",)),
    "events/p": Field("i1", ("E",)),
    "events/ms_to_idx": Field("u8", ("M",)),
    "frames/timestamps": Field("i8", ("T",)),
    "frames/rgb": Field("u1", ("T", "H", "W", 3)),
    "frames/radiance": Field("f2", ("T", "H", "W", 3), optional=True),
    "frames/depth": Field("f4", ("T", "H", "W"), optional=True),
    "frames/segmentation": Field("u2", ("T", "H", "W"), optional=True),
    "frames/normals": Field("f2", ("T", "H", "W", 3), optional=True),
    "frames/object_coordinates": Field("f2", ("T", "H", "W", 3), optional=True),
    "frames/forward_flow": Field("f4", ("T", "H", "W", 2), optional=True),
    "frames/backward_flow": Field("f4", ("T", "H", "W", 2), optional=True),
    "tracks/points": Field("f4", ("N", "T", 2)),
    "tracks/visible": Field("bool", ("N", "T")),
    "tracks/queries": Field("f4", ("N", 3)),
    "tracks/segment": Field("u2", ("N",)),
    "camera/K": Field("f8", (3, 3)),
    "camera/poses": Field("f8", ("T", 4, 4)),
    "objects/asset_id": Field("str", ("K",)),
    "objects/poses": Field("f8", ("K", "T", 4, 4)),
    "objects/is_dynamic": Field("bool", ("K",)),
    "objects/scale": Field("f4", ("K",)),
}

ATTRS = ("format_version", "eventkubric_version", "index", "seed", "split", "config", "fps", "num_frames",
         "width", "height", "camera_motion", "contrast_threshold_pos", "contrast_threshold_neg")

GROUPS = ("events", "frames", "tracks", "camera", "objects")

assert {f"frames/{name}" for name in ANNOTATIONS} == {k for k, f in FIELDS.items() if f.optional}


def dtype_matches(actual: np.dtype, expected: str) -> bool:
    """True when an h5py dataset dtype is the contract dtype (strings: any variable or fixed string)."""
    if expected == "str":
        return actual.kind in ("S", "U", "O")
    return np.dtype(actual) == np.dtype(expected)


def shape_problem(actual: tuple[int, ...], expected: tuple[str | int, ...], sizes: dict[str, int]) -> str | None:
    """Bind shape symbols in `sizes` (first use fixes them); return a message if the shape disagrees."""
    if len(actual) != len(expected):
        return f"has {len(actual)} dimensions {actual}, expected {len(expected)} {expected}"
    for got, want in zip(actual, expected):
        if isinstance(want, int):
            if got != want:
                return f"shape {actual} does not match {expected}"
        elif sizes.setdefault(want, got) != got:
            return f"shape {actual} disagrees with {want}={sizes[want]} seen elsewhere"
    return None
