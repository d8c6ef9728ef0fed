"""Feature-metric Lucas-Kanade: move each point so that a patch of features around it matches a template
patch, by Gauss-Newton steps from the coarsest pyramid level to the finest.

Why: the correlation's softmax-weighted mean offset is pulled toward the neighbourhood's centre wherever
the match is not sharp, which on 64x64 event stacks it rarely is, so a chain of such steps undershoots
(its displacements were half the true ones). A least-squares fit of a whole patch, against the step
before (frame to frame, as Lucas-Kanade tracks), uses every feature's gradient instead of one peak.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from eventkubric.tracker.encoder import feature_pyramid
from eventkubric.tracker.feature_sampling import neighbourhood_offsets, sample_features

ITERATIONS = 3  # Gauss-Newton steps per level
DAMPING = 1e-3  # added to the normal matrix's diagonal: a patch without texture does not move
INPUT_CHANNELS = 3  # the longest-window channels of an event stack, summed with their signs, align the input


@dataclass(frozen=True)
class Reach:
    """How far an alignment looks: pyramid levels used and the patch radius in cells."""

    levels: int
    radius: int


# on learned features: cells of 1 and 2 px at stride 1, 5x5 samples (3 levels: 0.315 against 0.325 held out,
# inference only); on the input: OpenCV's reach (cells of 1-8 px, 9x9 samples), held-out 0.41 untrained
FEATURES = Reach(levels=2, radius=2)
INPUT = Reach(levels=4, radius=4)


def input_pyramid(representations: torch.Tensor, levels: int) -> list[torch.Tensor]:
    """[B, T, C, H, W] event stacks -> `levels` levels of [B, T, 1, h, w]: the signed sum of their
    INPUT_CHANNELS longest-window channels over each item's 99th percentile of its magnitude, halved by
    2x2 means. Lucas-Kanade on this image tracks held-out 64x64 samples better than a trained tracker."""
    image = representations[:, :, :INPUT_CHANNELS].sum(2, keepdim=True)
    scale = torch.quantile(image.abs().flatten(1), 0.99, dim=1).clamp_min(1e-6)
    b, t = image.shape[:2]
    return [level.unflatten(0, (b, t))
            for level in feature_pyramid((image / scale.view(-1, 1, 1, 1, 1)).flatten(0, 1), levels)]


def patches(fmap: torch.Tensor, xy: torch.Tensor, cell: float, radius: int) -> torch.Tensor:
    """Features of the (2r+1)^2 samples, `cell` pixels apart, around xy: fmap [B, S, D, h, w] (a level
    whose cells span `cell` pixels), xy [B, S, N, 2] -> [B, S, N, P, D]."""
    b, s, n, _ = xy.shape
    offsets = neighbourhood_offsets(radius, xy.device, xy.dtype) * cell
    points = (xy[..., None, :] + offsets).reshape(b, s, -1, 2)
    return sample_features(fmap, points, cell).reshape(b, s, n, offsets.shape[0], -1)


def templates(pyramid: list[torch.Tensor], xy: torch.Tensor, stride: int, reach: Reach = FEATURES) -> list[torch.Tensor]:
    """The patch at xy [B, S, N, 2] on every level used, as `align` compares them."""
    return [patches(level, xy, stride * 2.0 ** i, reach.radius) for i, level in enumerate(pyramid[:reach.levels])]


def align(pyramid: list[torch.Tensor], xy: torch.Tensor, template: list[torch.Tensor], stride: int,
          reach: Reach = FEATURES) -> torch.Tensor:
    """xy [B, S, N, 2] moved so that the patches of `pyramid` (levels of [B, S, D, h, w]) around it match
    `template` (`templates` of the same shapes), coarse to fine; each step at most one cell."""
    def around(fmap: torch.Tensor, at: torch.Tensor, cell: float) -> torch.Tensor:
        return patches(fmap, at, cell, reach.radius)

    for level in reversed(range(min(reach.levels, len(pyramid)))):
        cell = stride * 2.0 ** level
        fmap = pyramid[level]
        half_x = xy.new_tensor([0.5 * cell, 0.0])
        half_y = xy.new_tensor([0.0, 0.5 * cell])
        for _ in range(ITERATIONS):
            residual = around(fmap, xy, cell) - template[level]
            gradient = torch.stack([around(fmap, xy + half_x, cell) - around(fmap, xy - half_x, cell),
                                    around(fmap, xy + half_y, cell) - around(fmap, xy - half_y, cell)], dim=-1) / cell
            normal = torch.einsum("...pdi,...pdj->...ij", gradient, gradient)
            normal = normal + DAMPING * torch.eye(2, device=xy.device, dtype=xy.dtype)
            rhs = torch.einsum("...pdi,...pd->...i", gradient, residual)
            step = torch.linalg.solve(normal, rhs[..., None])[..., 0]
            xy = xy - step.clamp(-cell, cell)
    return xy
