"""Training losses: iteration-weighted L1 track loss, visibility BCE and the feature-alignment loss.

All losses are computed per sliding window on the steps that window covers, and only where they are
defined: steps inside the sequence (not the repeated padding), at or after the track's query step.
"""

from __future__ import annotations

from collections.abc import Callable

import torch
import torch.nn.functional as F

from eventkubric.tracker.feature_sampling import neighbourhood_offsets, sample_features
from eventkubric.tracker.model import TrackerOutput


Sampler = Callable[[torch.Tensor, torch.Tensor], torch.Tensor]  # (fmaps, xy) -> features at xy


def _masked_mean(values: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    mask = mask.to(values.dtype)
    return (values * mask).sum() / mask.sum().clamp(min=1.0)


def _window_masks(output: TrackerOutput, queries: torch.Tensor, num_steps: int,
                  track_mask: torch.Tensor | None):
    """Per window: (absolute step slice, [B, S', N] mask of defined entries), S' = steps inside the clip.

    `track_mask` [B, N] (the loader's padding mask) removes padded tracks everywhere.
    """
    q_t = queries[..., 0].round().long()
    real = torch.ones_like(q_t, dtype=torch.bool) if track_mask is None else track_mask > 0.5
    for window in output.windows:
        stop = min(window.start + window.visibility_logits.shape[1], num_steps)
        steps = torch.arange(window.start, stop, device=queries.device)
        defined = (steps[None, :, None] >= q_t[:, None, :]) & (window.active & real)[:, None, :]
        yield window, slice(window.start, stop), defined


def track_loss(output: TrackerOutput, gt_tracks: torch.Tensor, gt_visibility: torch.Tensor,
               queries: torch.Tensor, gamma: float = 0.8, track_mask: torch.Tensor | None = None
               ) -> torch.Tensor:
    """L_tp = sum_m gamma^(M-m) * mean L1 (over x, y) at visible defined entries, averaged over windows."""
    total = gt_tracks.new_zeros(())
    windows = 0
    for window, steps, defined in _window_masks(output, queries, gt_tracks.shape[1], track_mask):
        mask = defined & (gt_visibility[:, steps] > 0.5)
        count = len(window.tracks)
        length = steps.stop - steps.start
        for m, estimate in enumerate(window.tracks, start=1):
            error = (estimate[:, :length] - gt_tracks[:, steps]).abs().mean(dim=-1)
            total = total + gamma ** (count - m) * _masked_mean(error, mask)
        windows += 1
    return total / max(windows, 1)


def visibility_loss(output: TrackerOutput, gt_visibility: torch.Tensor, queries: torch.Tensor,
                    track_mask: torch.Tensor | None = None) -> torch.Tensor:
    """L_vis = binary cross-entropy on the final visibility logits at defined entries."""
    total = gt_visibility.new_zeros(())
    windows = 0
    for window, steps, defined in _window_masks(output, queries, gt_visibility.shape[1], track_mask):
        length = steps.stop - steps.start
        bce = F.binary_cross_entropy_with_logits(window.visibility_logits[:, :length],
                                                 gt_visibility[:, steps].to(window.visibility_logits.dtype),
                                                 reduction="none")
        total = total + _masked_mean(bce, defined)
        windows += 1
    return total / max(windows, 1)


def mirror_steps(values: torch.Tensor, time_index: torch.Tensor | None = None, dim: int = 1) -> torch.Tensor:
    """Put a sample's steps into its twin's step order: out[:, j] = values[:, time_index[:, j]].

    `time_index` [B, T] is the loader's `twin_time_index` (the item step of each twin step); by default
    the twin is the plain time inversion, j -> T - 1 - j.
    """
    if time_index is None:
        return values.flip(dim)
    shape = [1] * values.dim()
    shape[0], shape[dim] = time_index.shape
    index = time_index.reshape(shape).expand(*values.shape[:dim], time_index.shape[1], *values.shape[dim + 1:])
    return values.gather(dim, index.long())


def feature_alignment_loss(descriptors: torch.Tensor, twin_descriptors: torch.Tensor,
                           mask: torch.Tensor | None = None) -> torch.Tensor:
    """L_fa = mean over points and steps of (1 - cos(d, d~))^2; both [B, T, N, D] already step-aligned."""
    cos = F.cosine_similarity(descriptors, twin_descriptors, dim=-1, eps=1e-8)
    error = (1.0 - cos) ** 2
    return error.mean() if mask is None else _masked_mean(error, mask)


def twin_descriptors(fmaps: torch.Tensor, tracks: torch.Tensor, twin_fmaps: torch.Tensor,
                     twin_tracks: torch.Tensor, time_index: torch.Tensor | None = None,
                     sample: Sampler = sample_features
                     ) -> tuple[torch.Tensor, torch.Tensor]:
    """Descriptors at the ground-truth tracks of a sample and of its twin (track k of the twin is track k
    of the sample), both in the twin's step order so entry j of one pairs with entry j of the other.
    `sample(fmaps, xy)` reads features where the model reads its own (the model's `descriptors`)."""
    d = mirror_steps(sample(fmaps, tracks), time_index)
    return d, sample(twin_fmaps, twin_tracks)


def matching_loss(sample: Sampler, fmaps: torch.Tensor, gt_tracks: torch.Tensor, gt_visibility: torch.Tensor,
                  queries: torch.Tensor, radius: int, temperature: float, stride: int,
                  track_mask: torch.Tensor | None = None) -> torch.Tensor:
    """L_match: at every visible step after its query, each query's descriptor is compared (cosine over
    `temperature`) with the features at its true position and at the (2r+1)^2 - 1 places one to r cells
    (`stride` px each) around it; the loss is the cross-entropy of picking the true one. It asks of the features
    exactly what the correlation needs, distinct neighbours and a stable look over time, which the track
    loss teaches only through the update transformer. `sample(fmaps, xy)` reads features as the model does.
    """
    b, t, n, _ = gt_tracks.shape
    q_t = queries[..., 0].round().long().clamp(0, t - 1)
    at_query = sample(fmaps, queries[:, None, :, 1:].expand(b, t, n, 2))
    query_desc = at_query.gather(1, q_t[:, None, :, None].expand(b, 1, n, at_query.shape[-1]))  # [B, 1, N, D]
    offsets = neighbourhood_offsets(radius, gt_tracks.device, gt_tracks.dtype) * stride
    k = offsets.shape[0]
    around = sample(fmaps, (gt_tracks[:, :, :, None] + offsets).reshape(b, t, n * k, 2)).reshape(b, t, n, k, -1)
    logits = F.cosine_similarity(around, query_desc[:, :, :, None], dim=-1, eps=1e-8) / temperature
    target = torch.full((b, t, n), k // 2, dtype=torch.long, device=gt_tracks.device)
    error = F.cross_entropy(logits.flatten(0, 2), target.flatten(), reduction="none").reshape(b, t, n)
    steps = torch.arange(t, device=gt_tracks.device)[None, :, None]
    mask = (gt_visibility > 0.5) & (steps > q_t[:, None, :])
    if track_mask is not None:
        mask &= track_mask[:, None, :] > 0.5
    return _masked_mean(error, mask)
