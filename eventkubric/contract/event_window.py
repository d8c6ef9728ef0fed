"""The one reader of events by time: `ms_to_idx` narrows each search to one millisecond of `events/t`, so
finding a window reads a few timestamps instead of scanning the whole stream. Both stored layouts are
read here, format 1's x, y, t, p columns and the block layouts of formats 2-4 (contract.event_codec), and
handed out decoded, so no caller knows which one a file holds.

`ms_to_idx[m]` is the index of the first event with t >= m * 1000 us (DSEC's meaning), m = 0 ..
floor(t_end / 1000).
"""

from __future__ import annotations

from pathlib import Path
from typing import Iterable

import h5py
import numpy as np

from eventkubric.contract.codecs import encoding_of
from eventkubric.contract.conventions import EVENT_DTYPE
from eventkubric.contract.event_codec import LAYOUTS, BlockEvents
from eventkubric.contract.sample_file import REGENERATE, open_sample
from eventkubric.contract.schema import EVENT_FIELDS, EVENT_T, EVENTS, MS_TO_IDX
from eventkubric.errors import SampleError


class EventWindow:
    """Events of an open sample file (or its `events` group), located by time and read by index."""

    def __init__(self, h5: h5py.File | h5py.Group):
        group = h5[EVENTS] if EVENTS in h5 else h5
        self.group = group
        encoding = encoding_of(group)
        if encoding is not None:
            if encoding not in LAYOUTS:
                raise SampleError(f"{h5.file.filename}: events have encoding '{encoding}', which this reader "
                                  f"does not know; update eventkubric")
            self.blocks: BlockEvents | None = BlockEvents(group, LAYOUTS[encoding])
            self.ms_to_idx = self.blocks.ms_to_idx
            return
        missing = [f.key for f in (*EVENT_FIELDS, MS_TO_IDX) if f.name not in group]
        if missing:
            raise SampleError(f"{h5.file.filename}: has no {missing[0]}, it is not a complete event file; "
                              f"{REGENERATE}")
        self.blocks = None
        self.t = group[EVENT_T.name]
        self.ms_to_idx = group[MS_TO_IDX.name][()].astype(np.int64)

    def __len__(self) -> int:
        return self.blocks.total if self.blocks is not None else self.t.shape[0]

    def index(self, time_us: int, side: str = "left") -> int:
        """First event index with t >= time_us (side 'left') or t > time_us ('right')."""
        if self.blocks is not None:
            return self.blocks.index(time_us, side)
        total, ms_to_idx = len(self), self.ms_to_idx
        if time_us < 0 or total == 0:
            return 0
        ms = int(time_us) // 1000
        low = int(ms_to_idx[min(ms, len(ms_to_idx) - 1)]) if len(ms_to_idx) else 0
        high = int(ms_to_idx[ms + 1]) if ms + 1 < len(ms_to_idx) else total
        low, high = min(low, total), min(max(high, low), total)
        return low + int(np.searchsorted(self.t[low:high], time_us, side=side))

    def indices(self, times_us: Iterable[int], side: str = "left") -> np.ndarray:
        """`index` of each time, as int64."""
        return np.array([self.index(int(tau), side) for tau in times_us], dtype=np.int64)

    def span(self, start_us: int | None = None, stop_us: int | None = None) -> tuple[int, int]:
        """Indices [a, b) of the events with start_us <= t < stop_us (None: from the start / to the end)."""
        start = 0 if start_us is None else self.index(start_us)
        stop = len(self) if stop_us is None else self.index(stop_us)
        return start, max(start, stop)

    def column(self, name: str, start: int, stop: int) -> np.ndarray:
        """One field (x, y, t or p) of the events [start, stop) by index."""
        if self.blocks is not None:
            return np.ascontiguousarray(self.blocks.read(start, stop)[name])
        return self.group[name][start:stop]

    def read(self, start: int, stop: int) -> np.ndarray:
        """Events [start, stop) by index as a structured EVENT_DTYPE array."""
        if self.blocks is not None:
            return self.blocks.read(start, stop)
        events = np.empty(max(stop - start, 0), dtype=EVENT_DTYPE)
        if len(events):
            for field in EVENT_FIELDS:
                events[field.name] = self.column(field.name, start, stop)
        return events

    def events(self, start_us: int | None = None, stop_us: int | None = None) -> np.ndarray:
        """Events with start_us <= t < stop_us as a structured array (fields x, y, t, p)."""
        return self.read(*self.span(start_us, stop_us))


def read_events(source: str | Path | h5py.File | h5py.Group, start_us: int | None = None,
                stop_us: int | None = None) -> np.ndarray:
    """Events of a sample file (path or open handle) with start_us <= t < stop_us."""
    if isinstance(source, (str, Path)):
        with open_sample(source) as h5:
            return EventWindow(h5).events(start_us, stop_us)
    return EventWindow(source).events(start_us, stop_us)
