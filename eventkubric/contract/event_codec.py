"""The lossless event layouts of formats 2-4: time blocks stored in pixel order (schema.EVENT_BLOCK_FIELDS,
EVENT_RUN_FIELDS).

The pixels that fire in a short span lie on a few moving edges: sorted by pixel index their steps are
small, where in time order each pixel costs 13+ bits. So each block is stored in (pixel, original) order as
`pixel_step` = 2*Δpixel + polarity bit and a time stream, then Blosc/zstd with byte shuffle. Formats 2 and 3
(`ms_blocks`) cut blocks of one millisecond and store each time within it (about 10 bits an event whatever
the order). Format 4 (`pixel_runs`) cuts blocks of 32 ms, where an edge crossing a pixel fires it several
times in one block (59 % of a paper sample's events follow an event of their pixel): a repeat's pixel step
is 0, its time is stored as the gap to the pixel's previous event and its polarity as the XOR with the
previous event's, which a passing edge nearly always repeats; seed 11's whole sample goes from 2.19 to
1.91 bytes/event. Decoding undoes the runs with segmented sums and one stable sort of each block's times,
which restores the (t, pixel) order exactly: the event stage emits events sorted by (t, pixel), stable, and
`encode_events` refuses any other order rather than reorder it. Measurements: docs/data.md, "Storage".
"""

from __future__ import annotations

from dataclasses import dataclass

import h5py
import numpy as np

from eventkubric.contract import h5io
from eventkubric.contract.conventions import EVENT_DTYPE
from eventkubric.contract.schema import (ATTR, ENCODING_ATTRS, EVENT_PIXEL_STEP, EVENT_T_IN_MS, EVENT_T_STEP, EVENTS,
                                         EVENTS_WIDTH_ATTR, MS_TO_IDX, Field)
from eventkubric.errors import InputError, SampleError

MS = 1000  # us; ms_to_idx has one entry per millisecond in every layout
CHUNK_EVENTS = 1 << 16  # events per HDF5 chunk
# zstd level of the streams when compressed at all: Blosc's highest, 6 % smaller than level 5 (measured on a
# 512² stream of 4.9 M events: 1.69 -> 1.59 bytes/event; 5.6 CPU-s to encode them, decoding as fast)
COMPRESSION_LEVEL = 9


@dataclass(frozen=True)
class EventLayout:
    """How one format cuts and codes its blocks."""

    encoding: str  # the events group's `encoding` attr
    block_ms: int
    time_stream: Field
    runs: bool  # times and polarities coded against the previous event (the pixel_runs layout)

    @property
    def block_us(self) -> int:
        return self.block_ms * MS


MS_BLOCKS = EventLayout("ms_blocks", 1, EVENT_T_IN_MS, runs=False)  # formats 2 and 3, read and written in tests
PIXEL_RUNS = EventLayout("pixel_runs", 32, EVENT_T_STEP, runs=True)  # format 4, what gen writes
LAYOUTS = {layout.encoding: layout for layout in (MS_BLOCKS, PIXEL_RUNS)}
POLARITY_REACH = 2  # a polarity is coded against the previous event's when that lies 0..2 pixel indices before
# (a repeat of the pixel: 0.04 bits; its row neighbours: ~0.5; measured on seed 11, docs/data.md)


def layout_of_version(version: int) -> EventLayout:
    """The event layout a sample file of format `version` (>= 2) holds."""
    return PIXEL_RUNS if version >= 4 else MS_BLOCKS


def block_ids(ms_to_idx: np.ndarray, total: int) -> np.ndarray:
    """The millisecond of each of `total` events, from ms_to_idx's block starts."""
    starts = np.asarray(ms_to_idx, dtype=np.int64)
    return np.repeat(np.arange(len(starts), dtype=np.int64), np.diff(np.append(starts, total)))


def encode_events(events: np.ndarray, ms_to_idx: np.ndarray, width: int,
                  layout: EventLayout = PIXEL_RUNS) -> dict[str, np.ndarray]:
    """The streams of `events` (EVENT_DTYPE, sorted by (t, pixel)) with their ms_to_idx, in `layout`."""
    t = events["t"].astype(np.int64)
    pixel = events["y"].astype(np.int64) * width + events["x"]
    if len(t) and np.any(np.diff(t * (pixel.max() + 1) + pixel) < 0):
        raise InputError("events must be sorted by (t, y*width + x), as the event stage writes them")
    if len(t) and np.any((t // MS) != block_ids(ms_to_idx, len(t))):
        raise InputError("ms_to_idx does not match the event times; rebuild it from events/t")
    starts = np.asarray(ms_to_idx, dtype=np.int64)[::layout.block_ms]
    order = per_block_order(pixel.astype(np.uint32), starts)
    pixel, time, polarity = pixel[order], t[order] % layout.block_us, (events["p"][order] > 0).astype(np.int64)
    step = np.diff(pixel, prepend=0)
    first = block_firsts(starts, len(t))
    step[first] = pixel[first]
    if layout.runs:
        repeat, near = run_links(step, first)
        time[1:][repeat[1:]] = np.diff(time)[repeat[1:]]
        polarity[1:][near[1:]] ^= polarity[:-1][near[1:]]
    return {EVENT_PIXEL_STEP.name: (step * 2 + polarity).astype(EVENT_PIXEL_STEP.dtype),
            layout.time_stream.name: time.astype(layout.time_stream.dtype)}


def block_firsts(block_starts: np.ndarray, total: int) -> np.ndarray:
    """[total] bool: which of `total` events opens its block."""
    first = np.zeros(total, dtype=bool)
    first[block_starts[block_starts < total]] = True
    return first


def run_links(step: np.ndarray, first: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Which events continue their pixel's run (time coded as the gap) and which lie within POLARITY_REACH of
    the event before (polarity coded as the XOR); never a block's first event."""
    inside = ~first
    return inside & (step == 0), inside & (step <= POLARITY_REACH)


def per_block_order(key: np.ndarray, block_starts: np.ndarray) -> np.ndarray:
    """The stable order by `key` within each block (blocks stay in place). One small sort per block
    stays in cache: 2x faster than one sort of a whole sample on a composite key."""
    order = np.empty(len(key), dtype=np.int64)
    bounds = np.append(block_starts, len(key)).tolist()
    for low, high in zip(bounds[:-1], bounds[1:]):
        if high > low:
            order[low:high] = np.argsort(key[low:high], kind="stable")
            order[low:high] += low
    return order


def segmented_sum(values: np.ndarray, linked: np.ndarray) -> np.ndarray:
    """Running sums of `values` that restart at every event not `linked` to the one before, modulo the range
    of `values`' unsigned dtype (exact where a run's sum fits it; the cumulative sums may wrap)."""
    sums = np.cumsum(values, dtype=values.dtype)
    restarts = np.flatnonzero(~linked)
    before = sums[restarts] - values[restarts]
    return sums - np.repeat(before, np.diff(np.append(restarts, len(values))))


def decode_blocks(step: np.ndarray, times: np.ndarray, first_block: int, block_starts: np.ndarray,
                  width: int, layout: EventLayout) -> np.ndarray:
    """EVENT_DTYPE events of whole blocks read from the streams; `block_starts`: each block's first index
    into them (the first is 0), `first_block`: the number of the first block."""
    total = len(step)
    lengths = np.diff(np.append(block_starts, total))
    sums = np.cumsum(step >> 1, dtype=np.uint32)  # wraps modulo 2**32, and so do the differences below
    before = np.where(block_starts > 0, sums[np.maximum(block_starts - 1, 0)], 0).astype(np.uint32)
    polarity = step & 1
    if layout.runs:
        repeat, near = run_links(step >> 1, block_firsts(block_starts, total))
        times = segmented_sum(times.astype(np.uint32), repeat)  # a block's times are < 2**16
        polarity = segmented_sum(polarity.astype(np.uint8), near) & 1  # the parity survives the wrap
    order = per_block_order(times.astype(np.uint16), block_starts)  # radix sorts; events stay in their block
    pixel = (sums - np.repeat(before, lengths))[order]
    out = np.empty(total, dtype=EVENT_DTYPE)
    row = (pixel / width).astype(np.uint32)  # exact: float64 division of ints < 2**32 by the width
    out["y"], out["x"] = row, pixel - row * np.uint32(width)
    base = (np.arange(len(block_starts), dtype=np.int64) + first_block) * layout.block_us
    out["t"] = np.repeat(base, lengths) + times[order].astype(np.int64)
    out["p"] = polarity[order].astype(np.int8) * 2 - 1
    return out


class BlockEvents:
    """The events of an open `events` group in a block layout, read by index or time (as EventWindow asks).
    The block last located by time stays decoded: a loader locates a window by time, then reads it."""

    def __init__(self, group: h5py.Group, layout: EventLayout):
        self.layout = layout
        missing = [f.name for f in (EVENT_PIXEL_STEP, layout.time_stream, MS_TO_IDX) if f.name not in group]
        if missing or EVENTS_WIDTH_ATTR not in group.attrs:
            raise SampleError(f"{group.file.filename}: events group of encoding '{layout.encoding}' lacks "
                              f"{(missing or [f'attr {EVENTS_WIDTH_ATTR}'])[0]}; regenerate the sample")
        self.step, self.times = group[EVENT_PIXEL_STEP.name], group[layout.time_stream.name]
        self.ms_to_idx = group[MS_TO_IDX.name][()].astype(np.int64)
        self.block_starts = self.ms_to_idx[::layout.block_ms]
        self.width = int(group.attrs[EVENTS_WIDTH_ATTR])
        self.total = self.step.shape[0]
        self._located: tuple[int, int, np.ndarray] = (-1, 0, np.empty(0, dtype=EVENT_DTYPE))  # block, first index, events

    def block_start(self, block: int) -> int:
        """Index of the first event of block `block` (the total past the last block)."""
        if block < 0:
            return 0
        return int(self.block_starts[block]) if block < len(self.block_starts) else self.total

    def index(self, time_us: int, side: str = "left") -> int:
        """First index with t >= time_us ('left') or t > time_us ('right'): one block decoded."""
        if time_us < 0:
            return 0
        block = int(time_us) // self.layout.block_us
        if self._located[0] != block:
            low = self.block_start(block)
            self._located = (block, low, self._decode(low, self.block_start(block + 1)))
        _, low, events = self._located
        return low + int(np.searchsorted(events["t"], int(time_us), side=side))

    def read(self, start: int, stop: int) -> np.ndarray:
        """Events [start, stop) in time order: the blocks that cover them are read and decoded whole (or
        taken from the block last located by time)."""
        start, stop = max(start, 0), min(stop, self.total)
        if stop <= start:
            return np.empty(0, dtype=EVENT_DTYPE)
        _, low, located = self._located
        if low <= start and stop <= low + len(located):
            return located[start - low:stop - low].copy()  # a caller's changes do not reach the block
        return self._decode(start, stop)

    def _decode(self, start: int, stop: int) -> np.ndarray:
        """Events [start, stop) (within the stream) from the whole blocks that cover them."""
        if stop <= start:
            return np.empty(0, dtype=EVENT_DTYPE)
        first = int(np.searchsorted(self.block_starts, start, side="right")) - 1
        last = int(np.searchsorted(self.block_starts, stop - 1, side="right")) - 1
        low, high = self.block_start(first), self.block_start(last + 1)
        starts = self.block_starts[first:last + 1] - low
        events = decode_blocks(self.step[low:high], self.times[low:high], first, starts, self.width, self.layout)
        return events[start - low:stop - low]


def write_block_events(parent: h5py.Group, events: np.ndarray, ms_to_idx: np.ndarray, width: int,
                       layout: EventLayout = PIXEL_RUNS, **storage) -> h5py.Group:
    """Create `parent/events` in `layout` from decoded events; `storage`: h5py dataset options
    (`event_storage` gives the sample file's)."""
    group = parent.create_group(EVENTS)
    for name, values in encode_events(events, ms_to_idx, width, layout).items():
        # a sample without events (a still scene) has empty streams: HDF5 chunks them only if resizable
        resizable = {"maxshape": (None,)} if len(values) == 0 else {}
        group.create_dataset(name, data=values, chunks=(min(max(len(values), 1), CHUNK_EVENTS),),
                             **resizable, **storage)
    group.create_dataset(MS_TO_IDX.name, data=ms_to_idx.astype(MS_TO_IDX.dtype))
    group.attrs.update({ENCODING_ATTRS[0]: layout.encoding, EVENTS_WIDTH_ATTR: width,
                        ATTR.num_events: len(events)})
    return group


def event_storage(level: int) -> dict:
    """h5py options of the event streams in a sample packed at compression `level` (0: uncompressed)."""
    return h5io.compression(COMPRESSION_LEVEL if level > 0 else 0)
