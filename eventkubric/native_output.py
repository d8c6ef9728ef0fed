"""Redirect what native libraries print at the file-descriptor level (Blender, Cycles, PyBullet).

C code writes to fds 1 and 2 directly (Blender's "Saved: ..." per render, PyBullet's build banner),
past Python's `sys.stdout`, so only moving the descriptors keeps the CLI's one-line errors, progress
bars and JSON output clean. Python's and C's stdio buffers are flushed on the way in and out, so nothing
buffered before lands in the sink or anything written inside leaks out after.
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import sys
from collections.abc import Iterator
from pathlib import Path

_LIBC = ctypes.CDLL(None)


def _flush() -> None:
    sys.stdout.flush()
    sys.stderr.flush()
    _LIBC.fflush(None)  # C stdio is block-buffered when stdout is not a terminal


@contextlib.contextmanager
def native_output_to(target: str | Path | int | None = None, fds: tuple[int, ...] = (1, 2)) -> Iterator[None]:
    """Point `fds` at `target` for the duration: None is /dev/null, a path is appended to, an int is an
    open descriptor (e.g. 2, to keep stdout for a JSON result). The previous descriptors come back after."""
    _flush()
    if isinstance(target, int):
        sink, own = target, False
    else:
        flags = os.O_WRONLY | os.O_CREAT | os.O_APPEND
        sink = os.open(os.devnull if target is None else target, flags, 0o644)
        own = True
    saved = [os.dup(fd) for fd in fds]
    try:
        for fd in fds:
            os.dup2(sink, fd)
        yield
    finally:
        _flush()
        for fd, copy in zip(fds, saved):
            os.dup2(copy, fd)
            os.close(copy)
        if own:
            os.close(sink)
