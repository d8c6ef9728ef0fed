"""Definitions that several stages share: the event record, frame times, sRGB.

Kept in the contract so the renderer, the event stage, the loader and the test-data writers cannot drift
apart (docs/design.md, "Conventions" and "The sample file").
"""

from __future__ import annotations

import numpy as np

from eventkubric.contract.schema import EVENT_FIELDS

# one event as a structured record (x, y, t, p), with the dtypes of the events/* datasets
EVENT_DTYPE = np.dtype([(f.name, f.dtype) for f in EVENT_FIELDS])


def frame_timestamps(num_frames: int, fps: float) -> np.ndarray:
    """Frame k at round(k * 1e6 / fps) microseconds from the sample start (int64)."""
    return np.round(np.arange(num_frames) * 1e6 / fps).astype(np.int64)


def srgb_encode(linear: np.ndarray) -> np.ndarray:
    """The sRGB transfer curve on linear radiance clipped to [0, 1]; float in [0, 1]."""
    c = np.clip(linear, 0.0, 1.0)
    return np.where(c <= 0.0031308, 12.92 * c, 1.055 * np.power(c, 1.0 / 2.4) - 0.055)


def srgb8(linear: np.ndarray) -> np.ndarray:
    """`frames/rgb` from linear radiance: the sRGB curve in 8 bits (round half to even)."""
    return np.round(srgb_encode(linear) * 255.0).astype(np.uint8)
