"""How a sample file is packed and published atomically into the dataset folder (`contract.layout`).

A sample becomes visible under `DATASET/samples/sample_XXXXXX.h5` only through `os.replace` of a complete,
closed and fsynced file, so a killed run never leaves a partial file under a final name.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any, Iterable

import h5py
import numpy as np

from eventkubric.atomic import atomic_path
from eventkubric.contract import h5io
from eventkubric.contract.codecs import encode, encoding_attrs, read_frames
from eventkubric.contract.conventions import srgb8
from eventkubric.contract.event_codec import event_storage, write_block_events
from eventkubric.contract.event_window import EventWindow
from eventkubric.contract.layout import sample_path
from eventkubric.contract.schema import (ATTR, ENCODINGS, EVENT_NOISE, EVENTS, FORMAT_VERSION, RADIANCE, RGB,
                                         RGB_DERIVED)


def write_text_atomic(path: str | Path, text: str) -> None:
    """Write a small text file so readers see either the old or the new content, never a mix."""
    with atomic_path(path) as tmp:
        tmp.write_text(text)


def write_json_atomic(path: str | Path, data: Any) -> None:
    write_text_atomic(path, json.dumps(data, indent=2, sort_keys=True) + "\n")


def stored_bytes(h5: h5py.File) -> dict[str, int]:
    """Bytes each top-level group occupies on disk after compression (the size the contract reports)."""
    sizes: dict[str, int] = {}

    def visit(name: str, obj: Any) -> None:
        if isinstance(obj, h5py.Dataset):
            group = name.split("/", 1)[0]
            sizes[group] = sizes.get(group, 0) + obj.id.get_storage_size()

    h5.visititems(visit)
    return sizes


def pack(work: h5py.File, target: str | Path, drop: Iterable[str], attrs: dict[str, Any],
         level: int = 5) -> None:
    """Copy every dataset of `work` except `drop` into a fresh file at `target` in FORMAT_VERSION (4): the annotations
    that the schema encodes (ENCODINGS) and the events are re-encoded at compression `level`, rgb is
    derived from radiance where radiance is kept (nothing stored twice), the rest copied as raw chunks.

    Copying, rather than deleting inside the work file, is what returns the dropped space: HDF5 does not
    shrink a file when datasets are unlinked.
    """
    dropped = set(drop)
    with h5py.File(target, "w") as out:
        for key, value in work.attrs.items():
            out.attrs[key] = value
        for group_name, group in work.items():
            if isinstance(group, h5py.Dataset):
                work.copy(group, out, name=group_name)
                continue
            if group_name == EVENTS:
                window = EventWindow(group)
                events = write_block_events(out, window.read(0, len(window)), window.ms_to_idx,
                                            int(work.attrs[ATTR.width]), **event_storage(level))
                if EVENT_NOISE.name in group:  # the blocks keep the decoded order, so the flags still align
                    work.copy(group[EVENT_NOISE.name], events, name=EVENT_NOISE.name)
                continue
            dest = out.require_group(group_name)
            for key, value in group.attrs.items():
                dest.attrs[key] = value
            derive_rgb = RADIANCE.key not in dropped and rgb_of_radiance(group)
            for name in group:
                key = f"{group_name}/{name}"
                if key in dropped:
                    continue
                if key == RGB.key and derive_rgb:
                    derived_rgb(group[name], dest)
                elif key in ENCODINGS:
                    encode_frames(group[name], dest, level)
                else:
                    work.copy(group[name], dest, name=name)
        for key, value in attrs.items():
            out.attrs[key] = value
        out.attrs[ATTR.format_version] = FORMAT_VERSION  # the layout written here
        out.attrs[ATTR.stored_bytes] = json.dumps(stored_bytes(out), sort_keys=True)


def encode_frames(source: h5py.Dataset, dest: h5py.Group, level: int) -> h5py.Dataset:
    """`source` (decoded values, [T, ...]) written into `dest` in its format 2 encoding, frame by frame."""
    key = source.name.lstrip("/")
    encoding = ENCODINGS[key]
    target = dest.create_dataset(source.name.rsplit("/", 1)[1], shape=source.shape, dtype=encoding.dtype,
                                 chunks=(1, *source.shape[1:]),
                                 **h5io.compression(level, encoding.bitshuffle))
    target.attrs.update(encoding_attrs(encoding))
    for k in range(source.shape[0]):
        target[k] = encode(key, read_frames(source, slice(k, k + 1)))[0]
    return target


def rgb_of_radiance(frames: h5py.Group) -> bool:
    """True when every rgb frame is the sRGB curve of the radiance frame beside it, as the render makes
    them: then rgb need not be stored (a sample rendered before that, or a hand-made one, keeps its own)."""
    if RGB.name not in frames or RADIANCE.name not in frames:
        return False
    rgb, radiance = frames[RGB.name], frames[RADIANCE.name]
    return all(np.array_equal(read_frames(rgb, k), srgb8(read_frames(radiance, k).astype(np.float32)))
               for k in range(rgb.shape[0]))


def derived_rgb(source: h5py.Dataset, dest: h5py.Group) -> h5py.Dataset:
    """`frames/rgb` as an empty dataset (no chunk is ever written, so it stores nothing) that readers
    fill from the radiance beside it (contract.codecs.read_frames)."""
    target = dest.create_dataset(RGB.name, shape=source.shape, dtype=RGB_DERIVED.dtype,
                                 chunks=(1, *source.shape[1:]))
    target.attrs.update(encoding_attrs(RGB_DERIVED))
    return target


def publish(packed: str | Path, root: str | Path, index: int) -> Path:
    """Flush a packed file to disk and atomically move it to its final name (work/ is inside the dataset,
    so this is a rename on one file system)."""
    with open(packed, "rb") as handle:
        os.fsync(handle.fileno())
    final = sample_path(root, index)
    os.replace(packed, final)
    return final
