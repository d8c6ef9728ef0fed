"""Format 2's lossless event layout: millisecond blocks in pixel order (schema.EVENT_BLOCK_FIELDS).

Within one millisecond the times are close to uniform (about 10 bits an event whatever the order), but
the pixels that fire lie on a few moving edges: sorted by pixel index their steps are small (about 6 bits),
where in time order each pixel costs 13+ bits. So each block `ms_to_idx[m] .. ms_to_idx[m+1]` is stored
in (pixel, original) order as `pixel_step` = 2*Δpixel + polarity bit (u4) and `t_in_ms` (u2), then
Blosc/zstd with byte shuffle. Decoding is one stable radix sort of each block's 16-bit times, which
restores the (t, pixel) order exactly: the event stage emits events sorted by (t, pixel), stable, and
`encode_events` refuses any other order rather than reorder it. Measurements: docs/data.md, "Storage".
"""

from __future__ import annotations

import h5py
import numpy as np

from eventkubric.contract import h5io
from eventkubric.contract.conventions import EVENT_DTYPE
from eventkubric.contract.schema import (ATTR, ENCODING_ATTRS, EVENT_PIXEL_STEP, EVENT_T_IN_MS, EVENTS,
                                         EVENTS_WIDTH_ATTR, MS_TO_IDX)
from eventkubric.errors import InputError, SampleError

ENCODING = "ms_blocks"  # the events group's `encoding` attr in format 2
BLOCK_US = 1000
CHUNK_EVENTS = 1 << 16  # events per HDF5 chunk: a 1-ms window decompresses about 400 KB of streams
# zstd level of the streams when compressed at all: Blosc's highest, 6 % smaller than level 5 (measured on a
# 512² stream of 4.9 M events: 1.69 -> 1.59 bytes/event; 5.6 CPU-s to encode them, decoding as fast)
COMPRESSION_LEVEL = 9


def block_ids(ms_to_idx: np.ndarray, total: int) -> np.ndarray:
    """The millisecond of each of `total` events, from ms_to_idx's block starts."""
    starts = np.asarray(ms_to_idx, dtype=np.int64)
    return np.repeat(np.arange(len(starts), dtype=np.int64), np.diff(np.append(starts, total)))


def encode_events(events: np.ndarray, ms_to_idx: np.ndarray, width: int) -> dict[str, np.ndarray]:
    """The format 2 streams of `events` (EVENT_DTYPE, sorted by (t, pixel)) with their ms_to_idx."""
    t = events["t"].astype(np.int64)
    pixel = events["y"].astype(np.int64) * width + events["x"]
    if len(t) and np.any(np.diff(t * (pixel.max() + 1) + pixel) < 0):
        raise InputError("events must be sorted by (t, y*width + x), as the event stage writes them")
    block = block_ids(ms_to_idx, len(t))
    if len(t) and np.any((t // BLOCK_US) != block):
        raise InputError("ms_to_idx does not match the event times; rebuild it from events/t")
    starts = np.asarray(ms_to_idx, dtype=np.int64)
    order = per_block_order(pixel.astype(np.uint32), starts)
    pixel = pixel[order]
    step = np.diff(pixel, prepend=0)
    first = starts[starts < len(t)]
    step[first] = pixel[first]
    polarity = (events["p"][order] > 0).astype(np.int64)
    return {EVENT_PIXEL_STEP.name: (step * 2 + polarity).astype(EVENT_PIXEL_STEP.dtype),
            EVENT_T_IN_MS.name: (t[order] - block * BLOCK_US).astype(EVENT_T_IN_MS.dtype)}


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


def decode_blocks(step: np.ndarray, t_in_ms: np.ndarray, first_ms: int, block_starts: np.ndarray,
                  width: int) -> np.ndarray:
    """EVENT_DTYPE events of whole blocks read from the streams; `block_starts`: each block's first index
    into them (the first is 0), `first_ms`: the millisecond of the first block."""
    total = len(step)
    lengths = np.diff(np.append(block_starts, total))
    sums = np.cumsum(step >> 1, dtype=np.uint32)  # wraps modulo 2**32, and so do the differences below
    before = np.where(block_starts > 0, sums[np.maximum(block_starts - 1, 0)], 0).astype(np.uint32)
    order = per_block_order(t_in_ms, block_starts)  # radix sorts on u2; events stay in their block
    pixel = (sums - np.repeat(before, lengths))[order]
    out = np.empty(total, dtype=EVENT_DTYPE)
    row = (pixel / width).astype(np.uint32)  # exact: float64 division of ints < 2**32 by the width
    out["y"], out["x"] = row, pixel - row * np.uint32(width)
    base = (np.arange(len(block_starts), dtype=np.int64) + first_ms) * BLOCK_US
    out["t"] = np.repeat(base, lengths) + t_in_ms[order]
    out["p"] = (step[order] & 1).astype(np.int8) * 2 - 1
    return out


class BlockEvents:
    """Format 2 events of an open `events` group, read by index or time (as EventWindow asks)."""

    def __init__(self, group: h5py.Group):
        missing = [f.name for f in (EVENT_PIXEL_STEP, EVENT_T_IN_MS, MS_TO_IDX) if f.name not in group]
        if missing or EVENTS_WIDTH_ATTR not in group.attrs:
            raise SampleError(f"{group.file.filename}: events group of encoding '{ENCODING}' lacks "
                              f"{(missing or [f'attr {EVENTS_WIDTH_ATTR}'])[0]}; regenerate the sample")
        self.step, self.t_in_ms = group[EVENT_PIXEL_STEP.name], group[EVENT_T_IN_MS.name]
        self.ms_to_idx = group[MS_TO_IDX.name][()].astype(np.int64)
        self.width = int(group.attrs[EVENTS_WIDTH_ATTR])
        self.total = self.step.shape[0]

    def block_start(self, ms: int) -> int:
        """Index of the first event of millisecond `ms` (the total past the last block)."""
        return int(self.ms_to_idx[ms]) if 0 <= ms < len(self.ms_to_idx) else (0 if ms < 0 else self.total)

    def index(self, time_us: int, side: str = "left") -> int:
        """First index with t >= time_us ('left') or t > time_us ('right'): one block's times counted."""
        if time_us < 0:
            return 0
        ms = int(time_us) // BLOCK_US
        low, high = self.block_start(ms), self.block_start(ms + 1)
        local = self.t_in_ms[low:high].astype(np.int64)
        offset = int(time_us) - ms * BLOCK_US
        return low + int(np.count_nonzero(local < offset if side == "left" else local <= offset))

    def read(self, start: int, stop: int) -> np.ndarray:
        """Events [start, stop) in time order: the blocks that cover them are read and decoded whole."""
        start, stop = max(start, 0), min(stop, self.total)
        if stop <= start:
            return np.empty(0, dtype=EVENT_DTYPE)
        first = int(np.searchsorted(self.ms_to_idx, start, side="right")) - 1
        last = int(np.searchsorted(self.ms_to_idx, stop - 1, side="right")) - 1
        low, high = self.block_start(first), self.block_start(last + 1)
        starts = self.ms_to_idx[first:last + 1] - low
        events = decode_blocks(self.step[low:high], self.t_in_ms[low:high], first, starts, self.width)
        return events[start - low:stop - low]


def write_block_events(parent: h5py.Group, events: np.ndarray, ms_to_idx: np.ndarray, width: int,
                       **storage) -> h5py.Group:
    """Create `parent/events` in format 2 from decoded events; `storage`: h5py dataset options
    (`event_storage` gives the sample file's)."""
    group = parent.create_group(EVENTS)
    for name, values in encode_events(events, ms_to_idx, width).items():
        # a sample without events (a still scene) has empty streams: HDF5 chunks them only if resizable
        resizable = {"maxshape": (None,)} if len(values) == 0 else {}
        group.create_dataset(name, data=values, chunks=(min(max(len(values), 1), CHUNK_EVENTS),),
                             **resizable, **storage)
    group.create_dataset(MS_TO_IDX.name, data=ms_to_idx.astype(MS_TO_IDX.dtype))
    group.attrs.update({ENCODING_ATTRS[0]: ENCODING, EVENTS_WIDTH_ATTR: width, ATTR.num_events: len(events)})
    return group



def event_storage(level: int) -> dict:
    """h5py options of the event streams in a sample packed at compression `level` (0: uncompressed)."""
    return h5io.compression(COMPRESSION_LEVEL if level > 0 else 0)
