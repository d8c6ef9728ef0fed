"""Feature-metric Lucas-Kanade: move each point so that a patch of features around it matches a template
patch, by Gauss-Newton steps from the coarsest pyramid level to the finest.

Why: the correlation's softmax-weighted mean offset is pulled toward the neighbourhood's centre wherever
the match is not sharp, which on 64x64 event stacks it rarely is, so a chain of such steps undershoots
(its displacements were half the true ones). A least-squares fit of a whole patch, against the step
before (frame to frame, as Lucas-Kanade tracks), uses every feature's gradient instead of one peak.
"""

from __future__ import annotations

import torch

from eventkubric.tracker.feature_sampling import neighbourhood_offsets, sample_features

PATCH_RADIUS = 2  # 5x5 samples per level, one cell apart
ITERATIONS = 3  # Gauss-Newton steps per level
LEVELS = 2  # coarsest level used: cells of 1 and 2 px at stride 1 (3 levels: 0.315 against 0.325 held out, inference only)
DAMPING = 1e-3  # added to the normal matrix's diagonal: a patch without texture does not move


def patches(fmap: torch.Tensor, xy: torch.Tensor, cell: float) -> torch.Tensor:
    """Features of the (2r+1)^2 samples, `cell` pixels apart, around xy: fmap [B, S, D, h, w] (a level
    whose cells span `cell` pixels), xy [B, S, N, 2] -> [B, S, N, P, D]."""
    b, s, n, _ = xy.shape
    offsets = neighbourhood_offsets(PATCH_RADIUS, xy.device, xy.dtype) * cell
    points = (xy[..., None, :] + offsets).reshape(b, s, -1, 2)
    return sample_features(fmap, points, cell).reshape(b, s, n, offsets.shape[0], -1)


def templates(pyramid: list[torch.Tensor], xy: torch.Tensor, stride: int) -> list[torch.Tensor]:
    """The patch at xy [B, S, N, 2] on every level used, as `align` compares them."""
    return [patches(level, xy, stride * 2.0 ** i) for i, level in enumerate(pyramid[:LEVELS])]


def align(pyramid: list[torch.Tensor], xy: torch.Tensor, template: list[torch.Tensor], stride: int) -> torch.Tensor:
    """xy [B, S, N, 2] moved so that the patches of `pyramid` (levels of [B, S, D, h, w]) around it match
    `template` (`templates` of the same shapes), coarse to fine; each step at most one cell."""
    for level in reversed(range(min(LEVELS, len(pyramid)))):
        cell = stride * 2.0 ** level
        fmap = pyramid[level]
        half_x = xy.new_tensor([0.5 * cell, 0.0])
        half_y = xy.new_tensor([0.0, 0.5 * cell])
        for _ in range(ITERATIONS):
            residual = patches(fmap, xy, cell) - template[level]
            gradient = torch.stack([patches(fmap, xy + half_x, cell) - patches(fmap, xy - half_x, cell),
                                    patches(fmap, xy + half_y, cell) - patches(fmap, xy - half_y, cell)], dim=-1) / cell
            normal = torch.einsum("...pdi,...pdj->...ij", gradient, gradient)
            normal = normal + DAMPING * torch.eye(2, device=xy.device, dtype=xy.dtype)
            rhs = torch.einsum("...pdi,...pd->...i", gradient, residual)
            step = torch.linalg.solve(normal, rhs[..., None])[..., 0]
            xy = xy - step.clamp(-cell, cell)
    return xy
