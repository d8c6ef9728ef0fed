"""Interpolation on a fixed number of torch threads, so a sample's bytes do not depend on the worker.

oneDNN splits the reduction of small convolutions (RIFE's coarse pyramid levels) across threads, so the
network's output depends on torch's intra-op thread count: flows differ by ~5e-6 px between 1 and 2
threads, enough to flip events that sit on a contrast threshold. The pipeline gives each worker a share
of the cores (`cores // workers`), so without this the bytes of a sample would follow `--workers`, the
backend and the machine's core count. With a fixed count (`upsample.threads`, part of the config and so
of the dataset's identity) they follow only the config and the CPU's instruction set.
"""

from __future__ import annotations

from contextlib import contextmanager
from typing import TYPE_CHECKING, Iterator, Sequence

import numpy as np
import torch

if TYPE_CHECKING:
    from eventkubric.upsample.interpolators import FramePair, Interpolator


@contextmanager
def torch_threads(count: int) -> Iterator[None]:
    """Run the block with exactly `count` intra-op threads, then restore the caller's setting."""
    before = torch.get_num_threads()
    if before != count:
        torch.set_num_threads(count)
    try:
        yield
    finally:
        if torch.get_num_threads() != before:
            torch.set_num_threads(before)


class FixedThreads:
    """An interpolator whose every call runs on `threads` intra-op threads, whatever the caller set."""

    def __init__(self, inner: "Interpolator", threads: int):
        self.inner, self.threads = inner, threads
        self.needs_depth = inner.needs_depth

    def __call__(self, pair: "FramePair", fractions: Sequence[float]) -> np.ndarray:
        with torch_threads(self.threads):
            return self.inner(pair, fractions)
