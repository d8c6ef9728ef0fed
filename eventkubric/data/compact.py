"""Compact loader items: integer event counts that a worker passes cheaply, normalised on the device.

A 24x10x512x512 float32 stack is 252 MB, and passing it from a DataLoader worker costs ~0.3 CPU-s (the
copy into shared memory and its page faults). The sample file's events sit on integer pixels, so the
mixed-density and histogram stacks are integer sums of +-1 before normalisation: int16 holds them exactly
in half the bytes. The worker splats straight into int16 and the per-channel standardisation moves to
the training step on the GPU, where it costs nothing on the CPU. `normalize_counts` gives the float32
values of `augment.normalize_channels`, bit for bit: both take the mean and variance of integers
(exact sums, in int64 here) and apply them with the same two float32 operations.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch

from eventkubric.data.augment import NORMALIZE_MODES
from eventkubric.errors import ConfigError, SampleError

COMPACT_DTYPE = np.int16
COMPACT_REPRESENTATIONS = ("mixed_density", "histogram")  # integer counts; the voxel grid splats in time
STACK_KEYS = ("representations", "twin_representations")


def check_compact(representation: str, noise_std: float, normalize: str) -> None:
    """ConfigError unless compact items can carry this representation exactly."""
    if normalize == "joint":
        raise ConfigError("compact items are normalised per channel and step on the device; the joint "
                          "normalisation (protocol 'etap') is not supported with them: use compact=False")
    if representation not in COMPACT_REPRESENTATIONS:
        raise ConfigError(f"compact items hold integer counts; representation '{representation}' is not one; "
                          f"use one of {COMPACT_REPRESENTATIONS} or compact=False")
    if noise_std > 0:
        raise ConfigError("compact items are normalised on the device, after the loader's noise would be "
                          "added; use noise_std=0 or compact=False")


def check_counts_fit(index: np.ndarray, num_pixels: int, source: object) -> None:
    """SampleError if a pixel may collect more events than int16 holds (events at flat pixel `index`)."""
    limit = np.iinfo(COMPACT_DTYPE).max
    if len(index) > limit and int(np.bincount(index, minlength=num_pixels).max()) > limit:
        raise SampleError(f"{source}: a pixel has more than {limit} events, beyond the compact items' "
                          "int16 counts; load it with compact=False")


def normalize_counts(counts: torch.Tensor, mode: str = "nonzero") -> torch.Tensor:
    """float32 [..., H, W] standardised per channel as `augment.normalize_channels` does, on counts' device."""
    if mode not in NORMALIZE_MODES:
        raise ConfigError(f"normalize '{mode}' is unknown; choose from {NORMALIZE_MODES}")
    values = counts.to(torch.float32)
    if mode == "none":
        return values
    rows = counts.flatten(-2).to(torch.int32)  # squares of int16 fit; torch sums integers in int64
    nonzero = rows != 0
    count = nonzero.sum(-1) if mode == "nonzero" else torch.full_like(rows[..., 0], rows.shape[-1])
    safe = count.clamp(min=1).to(torch.float64)
    mean = rows.sum(-1).to(torch.float64) / safe
    variance = (rows * rows).sum(-1).to(torch.float64) / safe - mean * mean
    flat = (count == 0) | (variance <= 0)  # as normalize_channels: only the mean removed, or nothing
    scale = torch.where(flat, 1.0, 1.0 / torch.where(flat, 1.0, variance).sqrt()).to(torch.float32)
    mean = torch.where(count == 0, 0.0, mean).to(torch.float32)
    out = (values - mean[..., None, None]) * scale[..., None, None]
    return out * nonzero.view_as(values) if mode == "nonzero" else out


def expand_batch(batch: dict[str, Any], normalize: str) -> dict[str, Any]:
    """The batch with its compact (integer) stacks turned into normalised float32; others untouched."""
    out = dict(batch)
    for key in STACK_KEYS:
        value = out.get(key)
        if isinstance(value, torch.Tensor) and not value.is_floating_point():
            out[key] = normalize_counts(value, normalize)
    return out
