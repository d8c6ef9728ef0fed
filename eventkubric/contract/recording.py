"""The events-only sample kind: a real recording imported by `eventkubric import` (docs/data.md,
"Real recordings"). It holds the events group and the attrs of `schema.RECORDING_ATTRS`, nothing else.

It has no rendered frames, but readers that step through a sample frame by frame (preview, the loader)
get a clock: frame k at round(k * 1e6 / fps) µs, as a generated sample's `frames/timestamps`, with fps
= RECORDING_FPS, ETAP's own time base (96 frames over 2.0 s, frame k at k * 2.0/95 s), so the loader's
`etap` protocol reads a recording at its own times, unscaled.
"""

from __future__ import annotations

import math

import h5py
import numpy as np

from eventkubric.contract.conventions import frame_timestamps
from eventkubric.contract.etap_time import ETAP_DURATION_S, ETAP_FRAMES
from eventkubric.contract.schema import ATTR, FRAME_TIMESTAMPS, RECORDING

RECORDING_FPS = (ETAP_FRAMES - 1) / ETAP_DURATION_S  # 47.5 Hz: the etap protocol's time_scale is then 1


def is_recording(h5: h5py.File) -> bool:
    """True for an imported real recording (attr kind = 'recording')."""
    return h5.attrs.get(ATTR.kind) == RECORDING


def clock_frames(last_event_us: int, fps: float = RECORDING_FPS) -> int:
    """Frames of the clock whose last frame is at or after the last event."""
    return math.ceil(last_event_us * fps / 1e6 - 1e-9) + 1


def frame_times(h5: h5py.File) -> np.ndarray:
    """A sample's frame times in µs (int64): `frames/timestamps`, or a recording's clock."""
    if FRAME_TIMESTAMPS.key in h5:
        return np.asarray(h5[FRAME_TIMESTAMPS.key][()], dtype=np.int64)
    return frame_timestamps(int(h5.attrs[ATTR.num_frames]), float(h5.attrs[ATTR.fps]))
