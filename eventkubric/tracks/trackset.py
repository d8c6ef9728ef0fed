"""The track stage's result and its `tracks/` group in the sample file (contract names and dtypes)."""

from __future__ import annotations

from dataclasses import dataclass

import h5py
import numpy as np

from eventkubric.contract.h5io import compression
from eventkubric.contract.schema import TRACK_POINTS, TRACK_QUERIES, TRACK_SEGMENT, TRACK_VISIBLE, TRACKS
from eventkubric.errors import InputError, SampleError


@dataclass
class TrackSet:
    """N point tracks over T frames, in the contract's pixel convention (pixel centres at integers)."""

    points: np.ndarray  # [N,T,2] float32 (x, y)
    visible: np.ndarray  # [N,T] bool
    queries: np.ndarray  # [N,3] float32 (frame, x, y)
    segment: np.ndarray  # [N] uint16, 0 = background
    reasons: np.ndarray | None = None  # [N,T] uint8 occlusion bit flags (eventkubric.tracks.visibility)
    distance: np.ndarray | None = None  # [N,T] float32 distance of the 3D point to the camera centre, m

    def __post_init__(self) -> None:
        self.points = np.asarray(self.points, dtype=np.float32)
        self.visible = np.asarray(self.visible, dtype=bool)
        self.queries = np.asarray(self.queries, dtype=np.float32)
        self.segment = np.asarray(self.segment, dtype=np.uint16)
        n = self.points.shape[0]
        if self.points.ndim != 3 or self.points.shape[2] != 2:
            raise InputError(f"track points have shape {list(self.points.shape)}, expected [N,T,2]")
        if self.visible.shape != self.points.shape[:2]:
            raise InputError(f"track visibility has shape {list(self.visible.shape)}, "
                             f"expected {list(self.points.shape[:2])} like the points")
        if self.queries.shape != (n, 3) or self.segment.shape != (n,):
            raise InputError(f"queries {list(self.queries.shape)} / segment {list(self.segment.shape)} "
                             f"do not match {n} tracks; expected [N,3] and [N]")
        if not np.all(np.isfinite(self.points)) or not np.all(np.isfinite(self.queries)):
            raise InputError("track points or queries hold NaN or inf")

    @property
    def num_tracks(self) -> int:
        return int(self.points.shape[0])


def write_tracks(h5file: h5py.File, trackset: TrackSet, level: int = 5) -> None:
    """Write `tracks/points`, `tracks/visible`, `tracks/queries`, `tracks/segment` (compressed).

    Refuses to overwrite an existing `tracks/` group, so a half-finished rewrite cannot mix two runs.
    """
    if TRACKS in h5file:
        raise SampleError(f"'{h5file.filename}' already has a tracks/ group; write tracks into a fresh sample")
    group = h5file.create_group(TRACKS)
    options = compression(level)
    for field, data in ((TRACK_POINTS, trackset.points), (TRACK_VISIBLE, trackset.visible),
                        (TRACK_QUERIES, trackset.queries), (TRACK_SEGMENT, trackset.segment)):
        group.create_dataset(field.name, data=data, dtype=field.dtype, **options)


def read_tracks(h5file: h5py.File) -> TrackSet:
    """Read a `tracks/` group back (occlusion reasons and distances are not stored)."""
    if TRACKS not in h5file:
        raise SampleError(f"'{h5file.filename}' has no tracks/ group; run the track stage first")
    group = h5file[TRACKS]
    return TrackSet(*(group[f.name][()] for f in (TRACK_POINTS, TRACK_VISIBLE, TRACK_QUERIES, TRACK_SEGMENT)))
