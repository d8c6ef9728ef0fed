"""The `events/` group of a sample file: x, y (u2), t (i8 us), p (i1) and ms_to_idx, written as events stream.

`ms_to_idx[m]` is the index of the first event with t >= m * 1000 us (DSEC's meaning), for m = 0 ..
floor(t_end / 1000), so a reader finds a time window with two small lookups instead of a scan of `t`.
"""

from __future__ import annotations

from pathlib import Path

import h5py
import numpy as np

from eventkubric.dataset import h5io
from eventkubric.errors import InputError, SampleError
from eventkubric.events.eventarray import EVENT_DTYPE

FIELDS = ("x", "y", "t", "p")
DEFAULT_CHUNK = 1 << 18  # events per HDF5 chunk and per write


class EventWriter:
    """Appends sorted event batches to `parent/name`, buffering at most `chunk_events` before each write."""

    def __init__(self, parent: h5py.Group, name: str = "events", chunk_events: int = DEFAULT_CHUNK,
                 compression_level: int = 5):
        if name in parent:
            raise InputError(f"'{parent.name}/{name}' already exists; events are written once per sample")
        self.group = parent.create_group(name)
        self._datasets = {field: h5io.growing_dataset(self.group, field, EVENT_DTYPE[field],
                                                      chunk=chunk_events, level=compression_level)
                          for field in FIELDS}
        self.chunk_events = chunk_events
        self._buffer: list[np.ndarray] = []
        self._buffered = 0
        self.count = 0  # events appended so far (written or buffered)
        self._last_t = np.iinfo(np.int64).min
        self._ms_to_idx: list[np.ndarray] = []
        self._next_ms = 0

    def append(self, events: np.ndarray) -> None:
        """Add events sorted by t and not earlier than any appended before."""
        if events.dtype != EVENT_DTYPE:
            raise InputError(f"events must have dtype {EVENT_DTYPE}, got {events.dtype}")
        if len(events) == 0:
            return
        t = events["t"]
        if t[0] < self._last_t or np.any(np.diff(t) < 0):
            raise InputError("events must be appended in non-decreasing time order")
        if t[0] < 0:
            raise InputError(f"event times must be >= 0 us from the sample start, got {t[0]}")
        self._index(t)
        self._last_t = int(t[-1])
        self.count += len(events)
        self._buffer.append(events)
        self._buffered += len(events)
        if self._buffered >= self.chunk_events:
            self.flush()

    def _index(self, t: np.ndarray) -> None:
        """ms_to_idx entries that this batch settles: every millisecond up to its last event."""
        last_ms = int(t[-1]) // 1000
        if last_ms < self._next_ms:
            return
        ms = np.arange(self._next_ms, last_ms + 1, dtype=np.int64)
        self._ms_to_idx.append(self.count + np.searchsorted(t, ms * 1000, side="left"))
        self._next_ms = last_ms + 1

    def flush(self) -> None:
        if not self._buffer:
            return
        batch = np.concatenate(self._buffer)
        for field in FIELDS:
            h5io.append(self._datasets[field], batch[field])
        self._buffer, self._buffered = [], 0

    def close(self, t_end_us: int | None = None) -> int:
        """Write what is buffered and ms_to_idx up to t_end_us (default: the last event); returns the count."""
        self.flush()
        t_end = self._last_t if t_end_us is None else int(t_end_us)
        if self.count and t_end < self._last_t:
            raise InputError(f"t_end {t_end} us is before the last event at {self._last_t} us")
        tail = max(t_end // 1000 + 1 - self._next_ms, 0) if t_end >= 0 else 0
        entries = np.concatenate([*self._ms_to_idx, np.full(tail, self.count, dtype=np.int64)])
        self.group.create_dataset("ms_to_idx", data=entries.astype(np.uint64))
        self.group.attrs["num_events"] = self.count
        return self.count

    def __enter__(self) -> EventWriter:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None and "ms_to_idx" not in self.group:
            self.close()


class EventReader:
    """Reads events of a sample file (path, open file or its `events` group) by time window via ms_to_idx."""

    def __init__(self, source: str | Path | h5py.File | h5py.Group):
        self._own = isinstance(source, (str, Path))
        try:
            handle = h5py.File(source, "r") if self._own else source
        except OSError as exc:
            raise SampleError(f"cannot open event file '{source}': {exc}") from None
        self._file = handle
        group = handle["events"] if "events" in handle else handle
        missing = [name for name in (*FIELDS, "ms_to_idx") if name not in group]
        if missing:
            message = f"'{handle.filename}' has no events/{missing[0]}; it is not a complete event file"
            self.close()
            raise SampleError(message)
        self.group = group
        self.ms_to_idx = group["ms_to_idx"][()].astype(np.int64)
        self._t = group["t"]

    def __len__(self) -> int:
        return self._t.shape[0]

    def index_at(self, t_us: int) -> int:
        """Index of the first event with t >= t_us."""
        return h5io.first_event_index(self._t, self.ms_to_idx, t_us)

    def slice(self, start: int, stop: int) -> np.ndarray:
        """Events [start, stop) by index as a structured array."""
        events = np.empty(max(stop - start, 0), dtype=EVENT_DTYPE)
        if len(events):
            for field in FIELDS:
                events[field] = self.group[field][start:stop]
        return events

    def window(self, t_start_us: int | None = None, t_end_us: int | None = None) -> np.ndarray:
        """Events with t_start_us <= t < t_end_us (None: from the start / to the end)."""
        start = 0 if t_start_us is None else self.index_at(t_start_us)
        stop = len(self) if t_end_us is None else self.index_at(t_end_us)
        return self.slice(start, max(start, stop))

    def close(self) -> None:
        if self._own:
            self._file.close()

    def __enter__(self) -> EventReader:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def read_events(source: str | Path | h5py.File | h5py.Group, t_start_us: int | None = None,
                t_end_us: int | None = None) -> np.ndarray:
    """Events of a sample file in [t_start_us, t_end_us) as a structured array (fields x, y, t, p)."""
    with EventReader(source) as reader:
        return reader.window(t_start_us, t_end_us)
