"""TAP-Vid metrics (occlusion accuracy, <delta^x, Jaccard) with the TAP-Vid array conventions.

Arrays: query_points [B, N, 3] as (t, y, x); gt/pred occluded [B, N, T] bool; gt/pred tracks
[B, N, T, 2] as (x, y). Every value is returned per video, shape [B]. The query step itself is never
scored; mode "first" scores the steps after it, mode "strided" every other step.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from eventkubric.errors import InputError

TAPVID_RESOLUTION = 256.0


def _as_array(name: str, value: Any, ndim: int) -> np.ndarray:
    array = np.asarray(value.detach().cpu() if hasattr(value, "detach") else value)
    if array.ndim != ndim:
        raise InputError(f"tap_metrics: {name} must have {ndim} dimensions, got shape {array.shape}")
    return array


def evaluation_mask(query_frames: np.ndarray, num_frames: int, query_mode: str) -> np.ndarray:
    """[B, N] query steps -> [B, N, T] True where a step is scored."""
    steps = np.arange(num_frames)[None, None, :]
    query = np.round(query_frames).astype(np.int64)[..., None]
    if query_mode == "first":
        return steps > query
    if query_mode == "strided":
        return steps != query
    raise InputError(f"tap_metrics: unknown query_mode '{query_mode}'; use 'first' or 'strided'")


def tap_metrics(query_points, gt_occluded, gt_tracks, pred_occluded, pred_tracks, query_mode: str = "first",
                thresholds=(1, 2, 4, 8, 16)) -> dict[str, np.ndarray]:
    """TAP-Vid definitions; thresholds are in the units of the tracks (pixels at 256x256 in TAP-Vid)."""
    queries = _as_array("query_points", query_points, 3)
    gt_occ = _as_array("gt_occluded", gt_occluded, 3).astype(bool)
    pred_occ = _as_array("pred_occluded", pred_occluded, 3).astype(bool)
    gt = _as_array("gt_tracks", gt_tracks, 4).astype(np.float64)
    pred = _as_array("pred_tracks", pred_tracks, 4).astype(np.float64)
    if not (gt_occ.shape == pred_occ.shape == gt.shape[:3] == pred.shape[:3]) or queries.shape[:2] != gt.shape[:2]:
        raise InputError("tap_metrics: shapes disagree; expected queries [B,N,3], occlusion [B,N,T], "
                         f"tracks [B,N,T,2], got {queries.shape}, {gt_occ.shape}, {pred_occ.shape}, "
                         f"{gt.shape}, {pred.shape}")
    scored = evaluation_mask(queries[..., 0], gt.shape[2], query_mode)
    with np.errstate(invalid="ignore", divide="ignore"):  # a video without scored points gives NaN
        return _scores(scored, gt_occ, pred_occ, gt, pred, thresholds)


def _scores(scored, gt_occ, pred_occ, gt, pred, thresholds) -> dict[str, np.ndarray]:
    visible, pred_visible = ~gt_occ, ~pred_occ
    axes = (1, 2)
    out: dict[str, np.ndarray] = {
        "occlusion_accuracy": np.sum((gt_occ == pred_occ) & scored, axis=axes) / np.sum(scored, axis=axes),
    }
    squared_error = np.sum((pred - gt) ** 2, axis=-1)
    visible_scored = np.sum(visible & scored, axis=axes)
    within_all, jaccard_all = [], []
    for threshold in thresholds:
        within = squared_error < threshold ** 2
        correct = within & visible
        true_positives = np.sum(correct & pred_visible & scored, axis=axes)
        false_positives = np.sum(((~visible) | (~within)) & pred_visible & scored, axis=axes)
        fraction = np.sum(correct & scored, axis=axes) / visible_scored
        jaccard = true_positives / (visible_scored + false_positives)
        out[f"pts_within_{threshold}"] = fraction
        out[f"jaccard_{threshold}"] = jaccard
        within_all.append(fraction)
        jaccard_all.append(jaccard)
    out["average_jaccard"] = np.mean(jaccard_all, axis=0)
    out["average_pts_within_thresh"] = np.mean(within_all, axis=0)
    return out


def to_tapvid_scale(xy: np.ndarray, width: int, height: int) -> np.ndarray:
    """Rescale (x, y) pixels to the 256x256 frame the TAP-Vid thresholds are defined at.

    Equivalent to scaling the thresholds by width/256 (height/256) and exact for non-square inputs.
    """
    scale = np.array([TAPVID_RESOLUTION / width, TAPVID_RESOLUTION / height])
    return np.asarray(xy, dtype=np.float64) * scale
