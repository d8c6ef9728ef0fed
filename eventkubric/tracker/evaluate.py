"""TAP evaluation of a tracker on loader items, beside two baselines for context: zero motion, and
constant velocity from the ground truth's first two steps after the query.

Loader items hold tracks as [T, N, 2] (x, y), visibility [T, N] and queries [N, 3] as (t, x, y); they are
turned into the TAP-Vid arrays of `tap_metrics` and rescaled to 256x256, where the thresholds 1..16 px
are defined (the same as scaling the thresholds to the input resolution). Padded tracks (the loader's
`track_mask`) are left out, so each video is scored on its real tracks only.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import torch
from torch.utils.data import DataLoader, Dataset

from eventkubric.tracker.metrics import TAPVID_RESOLUTION, tap_metrics, to_tapvid_scale
from eventkubric.tracker.model import EtapStyleTracker
from eventkubric.tracker.train import device_batch

SUMMARY_KEYS = ("average_jaccard", "average_pts_within_thresh", "occlusion_accuracy")


def tapvid_arrays(batch: dict, pred_tracks: torch.Tensor, pred_visible: torch.Tensor, rescale: bool = True):
    """Loader-layout tensors of one video (batch of 1) -> the five TAP-Vid arrays at 256x256 scale
    (at the input's own pixels with rescale=False, as ETAP's inference_offline.py scores)."""
    height, width = batch["representations"].shape[-2:] if rescale else (TAPVID_RESOLUTION,) * 2
    if "track_mask" in batch:
        keep = batch["track_mask"][0] > 0.5
        batch = {"queries": batch["queries"][:, keep], "tracks": batch["tracks"][:, :, keep],
                 "visibility": batch["visibility"][:, :, keep]}
        pred_tracks, pred_visible = pred_tracks[:, :, keep], pred_visible[:, :, keep]
    queries = batch["queries"].cpu().numpy()
    query_points = np.stack([queries[..., 0], queries[..., 2], queries[..., 1]], axis=-1)
    query_points[..., 1:] = to_tapvid_scale(query_points[..., 1:][..., ::-1], width, height)[..., ::-1]
    gt_tracks = to_tapvid_scale(batch["tracks"].cpu().numpy().transpose(0, 2, 1, 3), width, height)
    gt_occluded = batch["visibility"].cpu().numpy().transpose(0, 2, 1) < 0.5
    pred = to_tapvid_scale(pred_tracks.cpu().numpy().transpose(0, 2, 1, 3), width, height)
    pred_occluded = ~pred_visible.cpu().numpy().transpose(0, 2, 1)
    return query_points, gt_occluded, gt_tracks, pred_occluded, pred


def zero_motion(batch: dict) -> tuple[torch.Tensor, torch.Tensor]:
    """Every point stays at its query position and is always visible."""
    queries, tracks = batch["queries"], batch["tracks"]
    pred = queries[:, None, :, 1:].expand_as(tracks)
    return pred, torch.ones(tracks.shape[:3], dtype=torch.bool, device=tracks.device)


def constant_velocity(batch: dict) -> tuple[torch.Tensor, torch.Tensor]:
    """Every point moves on from its query with the ground-truth displacement between the query step and
    the next one (none for a query at the last step), always visible; before its query it holds still."""
    queries, tracks = batch["queries"], batch["tracks"]
    steps = tracks.shape[1]
    q_t = queries[..., 0].round().long().clamp(0, steps - 1)  # [B, N]
    at = tracks.gather(1, q_t[:, None, :, None].expand(-1, 1, -1, 2))[:, 0]
    after = tracks.gather(1, (q_t + 1).clamp(max=steps - 1)[:, None, :, None].expand(-1, 1, -1, 2))[:, 0]
    elapsed = (torch.arange(steps, device=tracks.device)[None, :, None] - q_t[:, None, :]).clamp(min=0)
    pred = queries[:, None, :, 1:] + elapsed[..., None].to(tracks.dtype) * (after - at)[:, None]
    return pred, torch.ones(tracks.shape[:3], dtype=torch.bool, device=tracks.device)


BASELINES = {"zero_motion": zero_motion, "constant_velocity": constant_velocity}


def tracker_predictions(model: EtapStyleTracker, batch: dict) -> tuple[torch.Tensor, torch.Tensor]:
    """Tracks and visible flags (probability > 0.5) of the ETAP-style tracker."""
    out = model(batch["representations"], batch["queries"], track_mask=batch.get("track_mask"))
    return out.tracks, torch.sigmoid(out.visibility_logits) > 0.5


@torch.no_grad()
def evaluate(model: torch.nn.Module, dataset: Dataset, query_mode: str = "first", batch_size: int = 1,
             device: str | torch.device = "cpu", num_workers: int = 0,
             predict: Callable[[torch.nn.Module, dict], tuple[torch.Tensor, torch.Tensor]] = tracker_predictions,
             rescale: bool = True,
             references: dict[str, Callable[[dict], tuple[torch.Tensor, torch.Tensor]]] | None = None) -> dict:
    """Mean over videos of every TAP-Vid metric, for the model and for each of `BASELINES`.

    `predict(model, batch)` gives tracks [B, T, N, 2] and visible flags [B, T, N]; `rescale=False`
    scores at the input's pixels instead of 256x256. `references` adds baselines of the caller's (name ->
    guess(batch)), such as `bench.image_reference.image_reference`, scored and reported like `BASELINES`.
    """
    model = model.to(device).eval()
    baselines = {**BASELINES, **(references or {})}
    per_video: dict[str, dict[str, list[np.ndarray]]] = {"model": {}, **{name: {} for name in baselines}}
    loader = DataLoader(dataset, batch_size=batch_size, shuffle=False, num_workers=num_workers)
    videos = 0
    for batch in loader:
        batch = device_batch(batch, device, dataset)
        predictions = {"model": predict(model, batch), **{name: guess(batch) for name, guess in baselines.items()}}
        for b in range(batch["tracks"].shape[0]):
            video = {k: v[b:b + 1] for k, v in batch.items() if torch.is_tensor(v) and v.dim() > 0}
            for name, (tracks, visible) in predictions.items():
                scores = tap_metrics(*tapvid_arrays(video, tracks[b:b + 1], visible[b:b + 1], rescale),
                                     query_mode=query_mode)
                for key, value in scores.items():
                    per_video[name].setdefault(key, []).append(value)
            videos += 1
    result: dict = {"num_videos": videos, "query_mode": query_mode,
                    "scored_at": f"{TAPVID_RESOLUTION}x{TAPVID_RESOLUTION}" if rescale else "input pixels"}
    for name, scores in per_video.items():
        result[name] = {key: float(np.nanmean(np.concatenate(values))) for key, values in scores.items()}
    return result


@torch.no_grad()
def mean_error_px(model: torch.nn.Module | None, dataset: Dataset) -> float:
    """Mean distance in input pixels between predicted and true positions at the visible steps after each
    track's query, over every item of `dataset` (padded tracks left out); `model` None scores zero motion.
    TAP-Vid's thresholds saturate at 16 px and hide sub-pixel precision; this reads both ends."""
    errors = []
    for i in range(len(dataset)):
        batch = {k: v[None] for k, v in dataset[i].items() if torch.is_tensor(v)}
        pred = zero_motion(batch)[0] if model is None else tracker_predictions(model.eval(), batch)[0]
        tracks, queries = batch["tracks"], batch["queries"]
        after = torch.arange(tracks.shape[1])[None, :, None] > queries[..., 0].round()[:, None, :]
        scored = (batch["visibility"] > 0.5) & after
        if "track_mask" in batch:
            scored &= batch["track_mask"][:, None, :] > 0.5
        errors.append((pred - tracks).norm(dim=-1)[scored])
    return float(torch.cat(errors).mean())


def format_summary(result: dict) -> str:
    """A small table of the headline numbers for the terminal."""
    lines = [f"{'':<18}" + "".join(f"{k:>28}" for k in SUMMARY_KEYS)]
    for name in ("model", *BASELINES):
        lines.append(f"{name:<18}" + "".join(f"{result[name][k]:>28.4f}" for k in SUMMARY_KEYS))
    lines.append(f"({result['num_videos']} videos, query mode '{result['query_mode']}', thresholds "
                 f"1/2/4/8/16 px at {result['scored_at']})")
    return "\n".join(lines)
