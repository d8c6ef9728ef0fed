"""Agreement of tracks with rendered passes they were not computed from (forward flow) or only partly
(depth away from the query frame): evidence that the geometry and the pixel convention are right.

Passes are bilinearly interpolated at the sub-pixel track position, only where the four pixels around it
all belong to the track's segment, so object boundaries do not mix two surfaces.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from eventkubric.tracks.trackset import TrackSet
from eventkubric.tracks.visibility import bilinear


def _bilinear(image: np.ndarray, xy: np.ndarray, segmentation: np.ndarray, segment: np.ndarray):
    """Values of `image` [H,W,...] at `xy` [M,2] and a mask of positions inside one segment's pixels."""
    height, width = segmentation.shape
    value, corners = bilinear(image, xy)
    clean = (xy[:, 0] >= 0) & (xy[:, 0] <= width - 1) & (xy[:, 1] >= 0) & (xy[:, 1] <= height - 1)
    for r, c in corners:
        clean &= segmentation[r, c] == segment
    return value, clean


def flow_errors(tracks: TrackSet, forward_flow: Any, segmentation: Any) -> np.ndarray:
    """|track displacement t->t+1 - rendered forward flow at the track| (px), for points visible at both."""
    errors = []
    for t in range(tracks.points.shape[1] - 1):
        both = np.flatnonzero(tracks.visible[:, t] & tracks.visible[:, t + 1])
        xy = tracks.points[both, t].astype(np.float64)
        flow, clean = _bilinear(np.asarray(forward_flow[t]), xy, np.asarray(segmentation[t]),
                                tracks.segment[both])
        moved = tracks.points[both, t + 1] - tracks.points[both, t]
        errors.append(np.linalg.norm(moved - flow, axis=-1)[clean])
    return np.concatenate(errors)


def depth_errors(tracks: TrackSet, depth: Any, segmentation: Any) -> np.ndarray:
    """|rendered depth at the track - the point's distance| / distance, for visible points."""
    if tracks.distance is None:
        raise ValueError("the track set carries no point distances (read back from a file?)")
    errors = []
    for t in range(tracks.points.shape[1]):
        on = np.flatnonzero(tracks.visible[:, t])
        rendered, clean = _bilinear(np.asarray(depth[t]), tracks.points[on, t].astype(np.float64),
                                    np.asarray(segmentation[t]), tracks.segment[on])
        distance = tracks.distance[on, t].astype(np.float64)
        errors.append((np.abs(rendered - distance) / distance)[clean])
    return np.concatenate(errors)
