"""Reading what the loader needs from one sample file: metadata, event slices located via ms_to_idx,
and tracks at the tracking frames. Every failure becomes a one-line SampleError naming the file.
"""

from __future__ import annotations

from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Iterator

import h5py
import hdf5plugin  # noqa: F401  (registers the Blosc filter the sample files use)
import numpy as np

from eventkubric.dataset import h5io
from eventkubric.errors import SampleError

REQUIRED = ("events/x", "events/y", "events/t", "events/p", "events/ms_to_idx", "frames/timestamps",
            "tracks/points", "tracks/visible")
REQUIRED_ATTRS = ("width", "height", "num_frames", "fps")
REGENERATE = "regenerate it with eventkubric-gen (rerunning completes missing samples)"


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


def _one_line(exc: BaseException) -> str:
    text = str(exc).strip().splitlines()
    return text[0] if text else type(exc).__name__


@contextmanager
def open_sample(path: Path) -> Iterator[h5py.File]:
    """Open a sample read-only; missing, truncated or unreadable files raise SampleError naming it.

    Errors raised while reading arrays inside the block (a truncated chunk, a missing dataset) are
    turned into SampleError too.
    """
    if not path.is_file():
        raise SampleError(f"{path}: sample file is missing; {REGENERATE} or remove it from the split file")
    try:
        handle = h5py.File(path, "r")
    except OSError as exc:
        raise SampleError(f"{path}: not a readable HDF5 file, probably truncated ({_one_line(exc)}); "
                          f"{REGENERATE}") from exc
    try:
        yield handle
    except (OSError, KeyError, ValueError) as exc:
        raise SampleError(f"{path}: cannot read sample data ({_one_line(exc)}); {REGENERATE}") from exc
    finally:
        handle.close()


def read_meta(h5: h5py.File, path: Path) -> SampleMeta:
    """Check the contract keys the loader relies on and return the sample's sizes and frame times."""
    missing = [key for key in REQUIRED if key not in h5] + [f"attr {a}" for a in REQUIRED_ATTRS
                                                          if a not in h5.attrs]
    if missing:
        raise SampleError(f"{path}: missing {', '.join(missing)} required by the data contract; {REGENERATE}")
    timestamps = np.asarray(h5["frames/timestamps"][:], dtype=np.int64)
    meta = SampleMeta(path=path, height=int(h5.attrs["height"]), width=int(h5.attrs["width"]),
                      num_frames=int(h5.attrs["num_frames"]), fps=float(h5.attrs["fps"]),
                      timestamps=timestamps,
                      num_events=int(h5["events/t"].shape[0]), num_tracks=int(h5["tracks/points"].shape[0]))
    if len(timestamps) != meta.num_frames or h5["tracks/points"].shape[1:] != (meta.num_frames, 2):
        raise SampleError(f"{path}: frames/timestamps {timestamps.shape} or tracks/points "
                          f"{h5['tracks/points'].shape} disagree with num_frames={meta.num_frames}; {REGENERATE}")
    return meta


def event_indices(h5: h5py.File, times_us: np.ndarray, side: str) -> np.ndarray:
    """For each time tau the first event index with t >= tau (side 'left') or t > tau (side 'right').

    ms_to_idx narrows each search to the events of one millisecond, so only those timestamps are read.
    """
    ms_to_idx = np.asarray(h5["events/ms_to_idx"][:], dtype=np.int64)
    t = h5["events/t"]
    return np.array([h5io.first_event_index(t, ms_to_idx, int(tau), side) for tau in times_us], dtype=np.int64)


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

    def __init__(self, h5: h5py.File, ranges: list[tuple[int, int]], fields: tuple[str, ...]):
        self._blocks = merge_ranges(ranges)
        self._offsets = np.cumsum([0] + [b - a for a, b in self._blocks])
        self.arrays = {}
        for name in fields:
            parts = [h5[f"events/{name}"][a:b] for a, b in self._blocks]
            dtype = h5[f"events/{name}"].dtype
            self.arrays[name] = parts[0] if len(parts) == 1 else np.concatenate(parts or [np.zeros(0, dtype)])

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
    """Track positions [S, N, 2] float32 and visibility [S, N] bool at the given frame indices."""
    points = np.asarray(h5["tracks/points"][:], dtype=np.float32)[:, frames]
    visible = np.asarray(h5["tracks/visible"][:], dtype=bool)[:, frames]
    return np.ascontiguousarray(points.transpose(1, 0, 2)), np.ascontiguousarray(visible.T)
