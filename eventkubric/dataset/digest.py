"""SHA-256 of a sample's content per group (events, tracks, frames, camera, objects), attrs left out.

A sample is a pure function of (config, seed, index), so these digests are what "the same sample" means:
the worker stores them in the `content_sha256` attr, the manifest copies them, and `validate --repair`
checks that a regenerated sample reproduces the digests recorded for the damaged one. Attrs are left out
because `timings` (wall seconds) differs on every run.
"""

from __future__ import annotations

import hashlib

import h5py


def _bytes(data: h5py.Dataset, start: int, step: int) -> bytes:
    """Decoded bytes of one slice; strings by value (an object array's own bytes are pointers)."""
    if h5py.check_string_dtype(data.dtype):
        values = data.asstr()[start:start + step] if data.ndim else [data.asstr()[()]]
        return "\0".join(values).encode()
    return (data[start:start + step] if data.ndim else data[()]).tobytes()


def content_digests(h5: h5py.File) -> dict[str, str]:
    """Per top-level group, SHA-256 over each dataset's name, dtype, shape and decoded bytes, read one
    leading-axis slice at a time so a paper-size sample never has to fit in memory."""
    digests: dict[str, str] = {}
    for group_name in sorted(h5):
        digest = hashlib.sha256()
        group = h5[group_name]
        for name in sorted(group) if isinstance(group, h5py.Group) else [""]:
            data = group[name] if name else group
            digest.update(f"{name}|{data.dtype.str}|{data.shape}".encode())
            step = max(1, (data.chunks or data.shape or (1,))[0]) if data.ndim else 1
            for start in range(0, data.shape[0] if data.ndim else 1, step):
                digest.update(_bytes(data, start, step))
        digests[group_name] = digest.hexdigest()
    return digests
