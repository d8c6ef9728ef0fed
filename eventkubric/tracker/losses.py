"""Training losses: iteration-weighted L1 track loss, visibility BCE and the feature-alignment loss.

All losses are computed per sliding window on the steps that window covers, and only where they are
defined: steps inside the sequence (not the repeated padding), at or after the track's query step.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F

from eventkubric.tracker.model import TrackerOutput
from eventkubric.tracker.sampling import sample_features


def _masked_mean(values: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    mask = mask.to(values.dtype)
    return (values * mask).sum() / mask.sum().clamp(min=1.0)


def _window_masks(output: TrackerOutput, queries: torch.Tensor, num_steps: int):
    """Per window: (absolute step slice, [B, S', N] mask of defined entries), S' = steps inside the clip."""
    q_t = queries[..., 0].round().long()
    for window in output.windows:
        stop = min(window.start + window.visibility_logits.shape[1], num_steps)
        steps = torch.arange(window.start, stop, device=queries.device)
        defined = (steps[None, :, None] >= q_t[:, None, :]) & window.active[:, None, :]
        yield window, slice(window.start, stop), defined


def track_loss(output: TrackerOutput, gt_tracks: torch.Tensor, gt_visibility: torch.Tensor,
               queries: torch.Tensor, gamma: float = 0.8) -> torch.Tensor:
    """L_tp = sum_m gamma^(M-m) * mean L1 (over x, y) at visible defined entries, averaged over windows."""
    total = gt_tracks.new_zeros(())
    windows = 0
    for window, steps, defined in _window_masks(output, queries, gt_tracks.shape[1]):
        mask = defined & (gt_visibility[:, steps] > 0.5)
        count = len(window.tracks)
        length = steps.stop - steps.start
        for m, estimate in enumerate(window.tracks, start=1):
            error = (estimate[:, :length] - gt_tracks[:, steps]).abs().mean(dim=-1)
            total = total + gamma ** (count - m) * _masked_mean(error, mask)
        windows += 1
    return total / max(windows, 1)


def visibility_loss(output: TrackerOutput, gt_visibility: torch.Tensor, queries: torch.Tensor) -> torch.Tensor:
    """L_vis = binary cross-entropy on the final visibility logits at defined entries."""
    total = gt_visibility.new_zeros(())
    windows = 0
    for window, steps, defined in _window_masks(output, queries, gt_visibility.shape[1]):
        length = steps.stop - steps.start
        bce = F.binary_cross_entropy_with_logits(window.visibility_logits[:, :length],
                                                 gt_visibility[:, steps].to(window.visibility_logits.dtype),
                                                 reduction="none")
        total = total + _masked_mean(bce, defined)
        windows += 1
    return total / max(windows, 1)


def mirror_steps(values: torch.Tensor, step_index: torch.Tensor | None = None, dim: int = 1) -> torch.Tensor:
    """Reorder a twin's time axis so that position t holds the twin's step mirrored to t.

    `step_index` [B, T] gives, for each step t of the sample, the twin step it corresponds to (the
    loader's mapping); by default the twin is the plain time inversion, t -> T - 1 - t.
    """
    if step_index is None:
        return values.flip(dim)
    shape = [1] * values.dim()
    shape[0], shape[dim] = step_index.shape
    index = step_index.reshape(shape).expand(*values.shape[:dim], step_index.shape[1], *values.shape[dim + 1:])
    return values.gather(dim, index.long())


def feature_alignment_loss(descriptors: torch.Tensor, twin_descriptors: torch.Tensor,
                           mask: torch.Tensor | None = None) -> torch.Tensor:
    """L_fa = mean over points and steps of (1 - cos(d, d~))^2; both [B, T, N, D] already step-aligned."""
    cos = F.cosine_similarity(descriptors, twin_descriptors, dim=-1, eps=1e-8)
    error = (1.0 - cos) ** 2
    return error.mean() if mask is None else _masked_mean(error, mask)


def twin_descriptors(fmaps: torch.Tensor, tracks: torch.Tensor, twin_fmaps: torch.Tensor,
                     twin_tracks: torch.Tensor, step_index: torch.Tensor | None = None,
                     point_index: torch.Tensor | None = None) -> tuple[torch.Tensor, torch.Tensor]:
    """Descriptors at the ground-truth tracks of a sample and of its twin, aligned step by step and point
    by point (`point_index` [B, N]: the twin track matching each sample track; identity by default)."""
    d = sample_features(fmaps, tracks)
    d_twin = mirror_steps(sample_features(twin_fmaps, twin_tracks), step_index)
    if point_index is not None:
        d_twin = d_twin.gather(2, point_index[:, None, :, None].long().expand_as(d_twin))
    return d, d_twin
