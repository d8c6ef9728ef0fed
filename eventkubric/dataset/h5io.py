"""Shared HDF5 conventions of the sample file: Blosc/zstd compression and chunk shapes.

Readers must `import hdf5plugin` (done here) so the Blosc filter is registered, as for DSEC.
"""

from __future__ import annotations

from typing import Any

import h5py
import hdf5plugin
import numpy as np

FORMAT_VERSION = 1


def compression(level: int = 5) -> dict[str, Any]:
    """h5py dataset keyword arguments for Blosc/zstd with byte shuffle (level 0: uncompressed), plus a
    Fletcher-32 checksum per chunk: Blosc does not notice every damaged byte inside a chunk, the checksum
    makes reading (and so `eventkubric validate`) fail on them."""
    if level <= 0:
        return {"fletcher32": True}
    blosc = hdf5plugin.Blosc(cname="zstd", clevel=level, shuffle=hdf5plugin.Blosc.SHUFFLE)
    return {**blosc, "fletcher32": True}


def frame_dataset(group: h5py.Group, name: str, num_frames: int, frame_shape: tuple[int, ...],
                  dtype: Any, level: int = 5, fill: Any = 0) -> h5py.Dataset:
    """A [T, ...] dataset chunked one frame at a time, so stages can write and read frame by frame."""
    shape = (num_frames, *frame_shape)
    return group.create_dataset(name, shape=shape, dtype=dtype, chunks=(1, *frame_shape),
                                fillvalue=np.array(fill, dtype=dtype), **compression(level))


def growing_dataset(group: h5py.Group, name: str, dtype: Any, chunk: int = 1 << 18,
                    level: int = 5) -> h5py.Dataset:
    """A 1-D resizable dataset for streams (events) appended chunk by chunk."""
    return group.create_dataset(name, shape=(0,), maxshape=(None,), dtype=dtype, chunks=(chunk,),
                                **compression(level))


def append(dataset: h5py.Dataset, values: np.ndarray) -> None:
    """Append a 1-D array to a resizable dataset."""
    if len(values) == 0:
        return
    start = dataset.shape[0]
    dataset.resize((start + len(values),))
    dataset[start:] = values


def first_event_index(t: h5py.Dataset | np.ndarray, ms_to_idx: np.ndarray, time_us: int,
                      side: str = "left") -> int:
    """First event index with t >= time_us (side 'left') or t > time_us ('right').

    `ms_to_idx[m]` (DSEC meaning: first index with t >= m*1000) narrows the search to one millisecond of
    `events/t`, so only those timestamps are read from the file.
    """
    total = t.shape[0]
    if time_us < 0 or total == 0:
        return 0
    ms = int(time_us) // 1000
    low = int(ms_to_idx[min(ms, len(ms_to_idx) - 1)]) if len(ms_to_idx) else 0
    high = int(ms_to_idx[ms + 1]) if ms + 1 < len(ms_to_idx) else total
    low, high = min(low, total), min(max(high, low), total)
    return low + int(np.searchsorted(t[low:high], time_us, side=side))
