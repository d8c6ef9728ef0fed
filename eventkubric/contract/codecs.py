"""Stated-precision encodings of frames/* annotations (formats 2 and 3, `contract.schema.ENCODINGS`).

An encoded dataset carries its encoding in attrs next to it (encoding, scale, offset, max_error,
error_units), so a reader needs no table to decode it, and a reader that meets an encoding it does not
know raises instead of handing back stored integers as if they were pixels or metres. Format 3 adds a
lossless left-neighbour predictor (`codec+left`) and `frames/rgb` derived from `frames/radiance`.
"""

from __future__ import annotations

from typing import Any

import h5py
import numpy as np

from eventkubric.contract.conventions import srgb8
from eventkubric.contract.schema import ENCODING_ATTRS, ENCODINGS, FIELDS, RADIANCE, RGB_DERIVED, Encoding
from eventkubric.errors import InputError, SampleError

FLOAT16_MAX = float(np.finfo(np.float16).max)
CODECS = ("float16", "linear", "integer", RGB_DERIVED.codec)
PREDICTORS = ("left",)
WIDTH_AXIS = 2  # of frames [T, H, W, ...]


def encoding_attrs(encoding: Encoding) -> dict[str, Any]:
    """The attrs written next to a dataset stored with `encoding`."""
    return dict(zip(ENCODING_ATTRS, (encoding.name, encoding.scale, 0.0, encoding.max_error,
                                     encoding.error_units)))


def _ordered(bits: np.ndarray) -> np.ndarray:
    """float16 bit patterns -> u2 in the order of their values (negative ones inverted), a bijection."""
    return np.where(bits & 0x8000, ~bits, bits | 0x8000).astype(np.uint16)


def _unordered(ordered: np.ndarray) -> np.ndarray:
    return np.where(ordered & 0x8000, ordered & 0x7FFF, ~ordered).astype(np.uint16)


def predict_left(values: np.ndarray, axis: int) -> np.ndarray:
    """Each element minus its left neighbour along `axis` (the first kept), in unsigned wrap-around."""
    unsigned = values.view(f"u{values.dtype.itemsize}")
    return np.diff(unsigned, axis=axis, prepend=np.zeros_like(np.take(unsigned, [0], axis=axis)))


def undo_left(residuals: np.ndarray, axis: int, dtype: str) -> np.ndarray:
    """`predict_left` undone: running sums along `axis`, modulo the integer's range, as `dtype`."""
    unsigned = residuals.view(f"u{residuals.dtype.itemsize}")
    return np.cumsum(unsigned, axis=axis, dtype=unsigned.dtype).view(dtype)


def encode(key: str, values: np.ndarray) -> np.ndarray:
    """Frames [T, H, W, ...] of dataset `key` as format 3 stores them (unchanged where the schema has no
    encoding)."""
    encoding = ENCODINGS.get(key)
    if encoding is None:
        return values
    values = np.asarray(values)
    if encoding.codec == "float16":
        finite = values[np.isfinite(values)]
        if finite.size and np.abs(finite).max() > FLOAT16_MAX:
            raise InputError(f"{key} holds {np.abs(finite).max():.4g}, beyond float16's {FLOAT16_MAX:g}; "
                             f"write it with format 1 (a float32 {key})")
        stored = _ordered(values.astype(np.float16).view(np.uint16))
    elif encoding.codec == "integer":
        stored = values.astype(encoding.dtype)
    else:
        if not np.isfinite(values).all():
            raise InputError(f"{key} holds NaN or inf, which the linear encoding cannot store; fix the render")
        limit = np.iinfo(encoding.dtype).max * encoding.scale
        if values.size and np.abs(values).max() > limit:
            raise InputError(f"{key} holds {np.abs(values).max():.4g}, beyond the encoding's range {limit:g}")
        stored = np.rint(values / encoding.scale).astype(encoding.dtype)
    return predict_left(stored, WIDTH_AXIS).view(encoding.dtype) if encoding.predictor else stored


def encoding_of(obj: h5py.Dataset | h5py.Group) -> str | None:
    """The `encoding` attr of a dataset or group as text (None: stored as the contract dtype)."""
    value = obj.attrs.get(ENCODING_ATTRS[0])
    return value.decode() if isinstance(value, bytes) else None if value is None else str(value)


def _parse(dataset: h5py.Dataset, name: str) -> tuple[str, str]:
    codec, _, predictor = name.partition("+")
    if codec not in CODECS or (predictor and predictor not in PREDICTORS):
        raise SampleError(f"{dataset.file.filename}: {dataset.name} has encoding '{name}', which this reader "
                          f"does not know; update eventkubric")
    return codec, predictor


def _frames_then_rest(selection: Any) -> tuple[Any, tuple]:
    """A selection split into what to read (its frame index, or every frame) and what to apply after
    decoding whole rows (a predictor needs them): (frames, rest of the selection after the frame axis)."""
    selection = selection if isinstance(selection, tuple) else (selection,)
    if any(part is Ellipsis for part in selection):
        return slice(None), selection
    return (selection[0], (slice(None), *selection[1:])) if selection else (slice(None), ())


def read_frames(dataset: h5py.Dataset, selection: Any = ()) -> np.ndarray:
    """`dataset[selection]` decoded to the contract's units and dtype: the one way readers take frames/*
    values out of a sample file."""
    name = encoding_of(dataset)
    if name is None:
        return dataset[selection]
    codec, predictor = _parse(dataset, name)
    if codec == RGB_DERIVED.codec:
        radiance = dataset.parent.get(RADIANCE.name)
        if radiance is None:
            raise SampleError(f"{dataset.file.filename}: {dataset.name} is derived from {RADIANCE.key}, which "
                              f"the file lacks; regenerate the sample")
        return srgb8(read_frames(radiance, selection).astype(np.float32))
    frames, rest = _frames_then_rest(selection) if predictor else (selection, ())
    stored = dataset[frames]
    if predictor:
        whole = stored.ndim == dataset.ndim  # a frame index drops the frame axis
        stored = undo_left(stored, WIDTH_AXIS - (not whole), dataset.dtype.str)
    field = FIELDS.get(dataset.name.lstrip("/"))
    dtype = np.dtype(field.dtype) if field is not None else np.float32
    if codec == "float16":
        values = (_unordered(stored) if predictor else stored.view(np.uint16)).view(np.float16).astype(dtype)
    elif codec == "integer":
        values = stored.astype(dtype)
    else:
        scale, offset = (float(dataset.attrs[name]) for name in ENCODING_ATTRS[1:3])
        values = (stored.astype(np.float64) * scale + offset).astype(dtype)
    if not rest:
        return values
    return values[rest[1:]] if stored.ndim < dataset.ndim else values[rest]


class DecodedDataset:
    """A stored frames/* dataset whose reads come back decoded, for code that indexes arrays (the upsampler
    takes any mapping of name -> array-like)."""

    def __init__(self, dataset: h5py.Dataset):
        self.dataset = dataset
        self.shape = dataset.shape

    def __len__(self) -> int:
        return self.shape[0]

    def __getitem__(self, selection: Any) -> np.ndarray:
        return read_frames(self.dataset, selection)


def decoded_frames(group: h5py.Group) -> dict[str, DecodedDataset]:
    """Every dataset of a frames group, decoded on read."""
    return {name: DecodedDataset(group[name]) for name in group}
