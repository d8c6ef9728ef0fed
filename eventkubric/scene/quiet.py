"""Silence what PyBullet's C code prints straight to the process's stdout/stderr.

PyBullet writes "pybullet build time ..." on import and "argv[0]=" on connect at file-descriptor level,
which would break the CLI's promise of one clear line on stderr; Python-level redirection can't catch it.
"""

from __future__ import annotations

import contextlib
import os
import sys
from collections.abc import Iterator


@contextlib.contextmanager
def silenced_native_output() -> Iterator[None]:
    """Point fds 1 and 2 at /dev/null for the duration, restoring them afterwards."""
    sys.stdout.flush()
    sys.stderr.flush()
    saved = [os.dup(1), os.dup(2)]
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, 1)
        os.dup2(devnull, 2)
        yield
    finally:
        os.dup2(saved[0], 1)
        os.dup2(saved[1], 2)
        for fd in (*saved, devnull):
            os.close(fd)
