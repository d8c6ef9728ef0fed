"""What the loader reads from one open sample file: metadata, the events of several index ranges, and
tracks at the tracking frames. Opening and locating events by time are the contract's
(`eventkubric.contract.sample_file.open_sample`, `eventkubric.contract.event_window.EventWindow`).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import h5py
import numpy as np

from eventkubric.contract.conventions import EVENT_DTYPE
from eventkubric.contract.event_window import EventWindow
from eventkubric.contract.recording import frame_times, is_recording
from eventkubric.contract.sample_file import REGENERATE
from eventkubric.contract.schema import ATTR, FRAME_TIMESTAMPS, MS_TO_IDX, TRACK_POINTS, TRACK_VISIBLE
from eventkubric.errors import SampleError

REQUIRED = (MS_TO_IDX.key, FRAME_TIMESTAMPS.key, TRACK_POINTS.key, TRACK_VISIBLE.key)  # events: EventWindow
RECORDING_REQUIRED = (MS_TO_IDX.key,)  # a real recording: no frames or tracks (contract.recording)
REQUIRED_ATTRS = ("width", "height", "num_frames", "fps")


@dataclass(frozen=True)
class SampleMeta:
    """The few facts about a sample that the loader needs before reading arrays."""

    path: Path
    height: int
    width: int
    num_frames: int
    fps: float
    timestamps: np.ndarray  # int64 [T] microseconds of the rendered frames
    num_events: int
    num_tracks: int


def read_meta(h5: h5py.File, path: Path) -> SampleMeta:
    """Check the contract keys the loader relies on and return the sample's sizes and frame times."""
    required = RECORDING_REQUIRED if is_recording(h5) else REQUIRED
    missing = [key for key in required if key not in h5] + [f"attr {a}" for a in REQUIRED_ATTRS
                                                          if a not in h5.attrs]
    if missing:
        raise SampleError(f"{path}: missing {', '.join(missing)} required by the data contract; {REGENERATE}")
    timestamps = frame_times(h5)
    shape = h5[TRACK_POINTS.key].shape if TRACK_POINTS.key in h5 else (0, len(timestamps), 2)
    meta = SampleMeta(path=path, height=int(h5.attrs[ATTR.height]), width=int(h5.attrs[ATTR.width]),
                      num_frames=int(h5.attrs[ATTR.num_frames]), fps=float(h5.attrs[ATTR.fps]),
                      timestamps=timestamps, num_events=len(EventWindow(h5)), num_tracks=int(shape[0]))
    if len(timestamps) != meta.num_frames or shape[1:] != (meta.num_frames, 2):
        raise SampleError(f"{path}: {FRAME_TIMESTAMPS.key} {timestamps.shape} or {TRACK_POINTS.key} "
                          f"{shape} disagree with num_frames={meta.num_frames}; {REGENERATE}")
    return meta


def merge_ranges(ranges: list[tuple[int, int]]) -> list[tuple[int, int]]:
    """Sorted, non-overlapping cover of the given half-open [start, end) ranges (empty ones dropped)."""
    merged: list[list[int]] = []
    for start, end in sorted(r for r in ranges if r[1] > r[0]):
        if merged and start <= merged[-1][1]:
            merged[-1][1] = max(merged[-1][1], end)
        else:
            merged.append([start, end])
    return [(a, b) for a, b in merged]


class EventSlices:
    """The events of several index ranges, each merged range read once; windows are views into them."""

    def __init__(self, events: EventWindow, ranges: list[tuple[int, int]], fields: tuple[str, ...]):
        self._blocks = merge_ranges(ranges)
        self._offsets = np.cumsum([0] + [b - a for a, b in self._blocks])
        parts = [events.read(a, b) for a, b in self._blocks]
        merged = parts[0] if len(parts) == 1 else np.concatenate(parts or [np.zeros(0, EVENT_DTYPE)])
        self.arrays = {name: np.ascontiguousarray(merged[name]) for name in fields}

    def window(self, start: int, end: int) -> dict[str, np.ndarray]:
        """Views of the events with file indices [start, end), which must lie inside one requested range."""
        if end <= start:
            return {name: values[:0] for name, values in self.arrays.items()}
        for (a, b), offset in zip(self._blocks, self._offsets):
            if a <= start and end <= b:
                return {name: values[offset + start - a: offset + end - a]
                        for name, values in self.arrays.items()}
        raise RuntimeError(f"event range [{start}, {end}) was not read")


def read_tracks(h5: h5py.File, frames: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Track positions [S, N, 2] float32 and visibility [S, N] bool at the given frame indices (N = 0 for
    a recording)."""
    if TRACK_POINTS.key not in h5:
        return np.zeros((len(frames), 0, 2), np.float32), np.zeros((len(frames), 0), bool)
    points = np.asarray(h5[TRACK_POINTS.key][:], dtype=np.float32)[:, frames]
    visible = np.asarray(h5[TRACK_VISIBLE.key][:], dtype=bool)[:, frames]
    return np.ascontiguousarray(points.transpose(1, 0, 2)), np.ascontiguousarray(visible.T)
