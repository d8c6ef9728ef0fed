"""Dense event representations: mixed-density stack, voxel grid and two-channel histogram.

All three are bilinear splats done with one `numpy.bincount` per call (no Python loop over events).
Pixel convention of the data contract: the centre of pixel (column i, row j) is at (i, j), so an event at
x = 3.0 lands entirely on column 3 and one at x = 3.25 puts 3/4 of its weight on column 3, 1/4 on 4.
Integer coordinates (the `u2` ones of the sample file) take an exact one-pixel fast path.
Inputs are a structured array with fields x, y, t, p or a mapping of equal-length arrays (numpy or
torch); events must be sorted by time (the most recent last). The result is numpy float32, or a torch
float32 tensor when the inputs were torch tensors.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from eventkubric.errors import InputError

try:  # torch is only needed to accept and return tensors; the splats themselves are numpy
    import torch
except ImportError:  # pragma: no cover - torch is a declared dependency
    torch = None


def _is_tensor(value: Any) -> bool:
    return torch is not None and isinstance(value, torch.Tensor)


def event_fields(events: Any, names: tuple[str, ...] = ("x", "y", "p")) -> tuple[list[np.ndarray], bool]:
    """The requested fields as numpy arrays, and whether the caller passed torch tensors."""
    if isinstance(events, np.ndarray) and events.dtype.names:
        missing = [n for n in names if n not in events.dtype.names]
        source: Mapping[str, Any] = events
        available = events.dtype.names
    elif isinstance(events, Mapping):
        missing = [n for n in names if n not in events]
        source = events
        available = tuple(events)
    else:
        raise InputError(f"events must be a structured array or a dict of arrays with fields "
                         f"{', '.join(names)}; got {type(events).__name__}")
    if missing:
        raise InputError(f"events lack field(s) {missing} (have {list(available)}); "
                         f"pass x, y, t, p as in the sample file's events/ group")
    was_tensor = any(_is_tensor(source[n]) for n in names)
    arrays = [source[n].detach().cpu().numpy() if _is_tensor(source[n]) else np.asarray(source[n])
              for n in names]
    lengths = {len(a) for a in arrays}
    if len(lengths) > 1:
        raise InputError(f"event fields have different lengths {sorted(lengths)}; give one value per event")
    return arrays, was_tensor


def _output(array: np.ndarray, as_tensor: bool) -> Any:
    return torch.from_numpy(array) if as_tensor else array


def splat(x: np.ndarray, y: np.ndarray, weights: np.ndarray, channels: np.ndarray | None,
          num_channels: int, height: int, width: int) -> np.ndarray:
    """Bilinear splat of weighted points into float32 [num_channels, H, W]; corners off the image drop."""
    size = height * width
    if np.issubdtype(x.dtype, np.integer) and np.issubdtype(y.dtype, np.integer):
        xi, yi = x.astype(np.int64), y.astype(np.int64)
        keep = (xi >= 0) & (xi < width) & (yi >= 0) & (yi < height)
        index = yi * width + xi
        if channels is not None:
            index += channels.astype(np.int64) * size
        if not keep.all():
            index, w = index[keep], weights[keep]
        else:
            w = weights
        flat = np.bincount(index, weights=w, minlength=num_channels * size)
        return flat.astype(np.float32).reshape(num_channels, height, width)
    xf, yf = x.astype(np.float64), y.astype(np.float64)
    x0, y0 = np.floor(xf), np.floor(yf)
    fx, fy = xf - x0, yf - y0
    x0, y0 = x0.astype(np.int64), y0.astype(np.int64)
    offset = 0 if channels is None else channels.astype(np.int64) * size
    indices, values = [], []
    for dx, dy, w in ((0, 0, (1 - fx) * (1 - fy)), (1, 0, fx * (1 - fy)),
                      (0, 1, (1 - fx) * fy), (1, 1, fx * fy)):
        cx, cy = x0 + dx, y0 + dy
        keep = (cx >= 0) & (cx < width) & (cy >= 0) & (cy < height) & (w > 0)
        indices.append(((cy * width + cx) + offset)[keep])
        values.append((w * weights)[keep])
    flat = np.bincount(np.concatenate(indices), weights=np.concatenate(values),
                       minlength=num_channels * size)
    return flat.astype(np.float32).reshape(num_channels, height, width)


def nested_counts(num_events: int, num_bins: int) -> np.ndarray:
    """Events in each mixed-density channel: floor(N / 2^c) for c = 0 .. num_bins-1."""
    return np.array([num_events >> c for c in range(num_bins)], dtype=np.int64)


def mixed_density_from_arrays(x: np.ndarray, y: np.ndarray, p: np.ndarray, height: int, width: int,
                              num_bins: int = 10) -> np.ndarray:
    """Mixed-density stack of all given events (most recent last), the array-level core of the contract.

    Each event is splatted once into the innermost channel that holds it; the nested channels are then a
    reverse cumulative sum, so the cost is one bincount however many channels there are.
    """
    counts = nested_counts(len(x), num_bins)
    lengths = counts - np.append(counts[1:], 0)
    # oldest events first: segment 0 (in channel 0 only) ... segment B-1 (in every channel)
    segments = np.repeat(np.arange(num_bins, dtype=np.int64), lengths)
    start = len(x) - counts[0]
    parts = splat(x[start:], y[start:], p[start:].astype(np.float64), segments, num_bins, height, width)
    return np.cumsum(parts[::-1], axis=0)[::-1].copy()


def _check_common(height: int, width: int, num_bins: int, num_events: int | None) -> None:
    if height <= 0 or width <= 0:
        raise InputError(f"height and width must be positive, got {height}x{width}")
    if num_bins <= 0:
        raise InputError(f"num_bins must be positive, got {num_bins}")
    if num_events is not None and num_events < 0:
        raise InputError(f"num_events must be >= 0 or None (all events), got {num_events}")


def _most_recent(arrays: list[np.ndarray], num_events: int | None) -> list[np.ndarray]:
    if num_events is None or num_events >= len(arrays[0]):
        return arrays
    return [a[len(a) - num_events:] for a in arrays]


def mixed_density_stack(events: Any, height: int, width: int, num_bins: int = 10,
                        num_events: int | None = None) -> Any:
    """Contract: float32 [num_bins, H, W]; channel c is the bilinear +-1 polarity splat of the most
    recent floor(N / 2^c) events, N = min(num_events, len(events)) (all events when num_events is None).
    """
    _check_common(height, width, num_bins, num_events)
    arrays, as_tensor = event_fields(events)
    x, y, p = _most_recent(arrays, num_events)
    return _output(mixed_density_from_arrays(x, y, p, height, width, num_bins), as_tensor)


def voxel_grid(events: Any, height: int, width: int, num_bins: int = 5,
               num_events: int | None = None) -> Any:
    """float32 [num_bins, H, W]: +-1 polarity splatted bilinearly in x, y and in time, where the window's
    first event is at bin 0 and its last at bin num_bins-1 (all at bin 0 when they share one time).
    """
    _check_common(height, width, num_bins, num_events)
    arrays, as_tensor = event_fields(events, ("x", "y", "t", "p"))
    x, y, t, p = _most_recent(arrays, num_events)
    if len(t) == 0:
        return _output(np.zeros((num_bins, height, width), np.float32), as_tensor)
    t = t.astype(np.float64)
    span = t[-1] - t[0]
    tn = (num_bins - 1) * (t - t[0]) / span if span > 0 else np.zeros_like(t)
    b0 = np.minimum(np.floor(tn).astype(np.int64), num_bins - 1)
    ft = tn - b0
    b1 = np.minimum(b0 + 1, num_bins - 1)
    pol = p.astype(np.float64)
    grid = splat(np.concatenate([x, x]), np.concatenate([y, y]),
                 np.concatenate([pol * (1 - ft), pol * ft]), np.concatenate([b0, b1]),
                 num_bins, height, width)
    return _output(grid, as_tensor)


def event_histogram(events: Any, height: int, width: int, num_events: int | None = None) -> Any:
    """float32 [2, H, W]: bilinear counts of positive (channel 0) and negative (channel 1) events."""
    _check_common(height, width, 2, num_events)
    arrays, as_tensor = event_fields(events)
    x, y, p = _most_recent(arrays, num_events)
    channel = (np.asarray(p) < 0).astype(np.int64)
    return _output(splat(x, y, np.ones(len(x)), channel, 2, height, width), as_tensor)
