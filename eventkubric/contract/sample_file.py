"""The one way to open a sample file for reading: every failure is a one-line SampleError naming the file
and how to fix it, whether it happens on opening or while reading arrays inside the block.
"""

from __future__ import annotations

from contextlib import contextmanager
from pathlib import Path
from typing import Iterator

import h5py
import hdf5plugin  # noqa: F401  (registers the Blosc filter the sample files use)

from eventkubric.errors import SampleError

REGENERATE = "regenerate it with eventkubric-gen (rerunning completes missing samples)"


def one_line(exc: BaseException) -> str:
    """The first line of an exception's message, or its type when it has none."""
    text = str(exc).strip().splitlines()
    return text[0] if text else type(exc).__name__


@contextmanager
def open_sample(path: str | Path) -> Iterator[h5py.File]:
    """Open a sample read-only; missing, truncated or unreadable files raise SampleError naming it.

    Errors raised while reading arrays inside the block (a damaged chunk, a missing dataset) are turned
    into SampleError too.
    """
    path = Path(path)
    if not path.is_file():
        raise SampleError(f"{path}: sample file is missing; {REGENERATE} or remove it from the split file")
    try:
        handle = h5py.File(path, "r")
    except OSError as exc:
        raise SampleError(f"{path}: not a readable HDF5 file, probably truncated ({one_line(exc)}); "
                          f"{REGENERATE}") from exc
    try:
        yield handle
    except (OSError, KeyError, ValueError) as exc:
        raise SampleError(f"{path}: unreadable sample data ({one_line(exc)}); {REGENERATE}") from exc
    finally:
        handle.close()
