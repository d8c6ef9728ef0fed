"""Bilinear sampling of the tracker's feature maps at pixel positions and its multi-level 7x7 correlation.

Positions are in input pixels (pixel centre (i, j) at (i, j), docs/design.md). A level-l cell spans
4 * 2**l input pixels, so a position maps to the same physical place on every level.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F

from eventkubric.tracker.encoder import STRIDE


def _normalise(xy: torch.Tensor, fmap: torch.Tensor, cell: float) -> torch.Tensor:
    """Pixel positions -> grid_sample's [-1, 1] coordinates (align_corners=False) for this map."""
    h, w = fmap.shape[-2:]
    extent = torch.tensor([w * cell, h * cell], device=xy.device, dtype=xy.dtype)
    return 2.0 * (xy + 0.5) / extent - 1.0


def sample_features(fmaps: torch.Tensor, xy: torch.Tensor, cell: float = STRIDE) -> torch.Tensor:
    """fmaps [B, T, D, h, w], xy [B, T, N, 2] (pixels) -> [B, T, N, D], zero outside the map."""
    b, t, d, h, w = fmaps.shape
    grid = _normalise(xy, fmaps, cell).reshape(b * t, -1, 1, 2)
    out = F.grid_sample(fmaps.reshape(b * t, d, h, w), grid, mode="bilinear", padding_mode="zeros",
                        align_corners=False)  # [B*T, D, N, 1]
    return out.squeeze(-1).transpose(1, 2).reshape(b, t, -1, d)


def neighbourhood_offsets(radius: int, device: torch.device, dtype: torch.dtype) -> torch.Tensor:
    """[(2r+1)^2, 2] integer (dx, dy) offsets, row-major in dy then dx."""
    r = torch.arange(-radius, radius + 1, device=device, dtype=dtype)
    dy, dx = torch.meshgrid(r, r, indexing="ij")
    return torch.stack([dx, dy], dim=-1).reshape(-1, 2)


def similarity_inputs(pyramid: list[torch.Tensor], descriptors: torch.Tensor, cosine: bool
                      ) -> tuple[list[torch.Tensor], torch.Tensor, float]:
    """What `correlation` dots, prepared once per window rather than per lookup: unit vectors for cosines,
    so a place ranks by how it matches, not by how strong its features are (a component shared by every
    cell dominates raw dot products); otherwise the features as they are, products scaled by 1/sqrt(D).
    -> (pyramid, descriptors, scale)."""
    if cosine:
        return [F.normalize(level, dim=2) for level in pyramid], F.normalize(descriptors, dim=-1), 1.0
    return pyramid, descriptors, descriptors.shape[-1] ** -0.5


def correlation(pyramid: list[torch.Tensor], xy: torch.Tensor, descriptors: torch.Tensor,
                radius: int, stride: int = STRIDE, scale: float = 1.0) -> torch.Tensor:
    """`scale` times the dot products of each descriptor with its (2r+1)^2 neighbourhood on every level.

    pyramid: levels of [B, S, D, h_l, w_l]; xy [B, S, N, 2]; descriptors [B, S, N, D]
    -> [B, S, N, levels * (2r+1)^2]; `similarity_inputs` makes them cosines or scaled dot products.
    """
    b, s, n, d = descriptors.shape
    offsets = neighbourhood_offsets(radius, xy.device, xy.dtype)
    k = offsets.shape[0]
    out = []
    for level, fmap in enumerate(pyramid):
        cell = stride * 2 ** level
        points = xy.unsqueeze(3) + offsets * cell  # [B, S, N, K, 2]
        grid = _normalise(points, fmap, cell).reshape(b * s, n, k, 2)
        h, w = fmap.shape[-2:]
        sampled = F.grid_sample(fmap.reshape(b * s, d, h, w), grid, mode="bilinear",
                                padding_mode="zeros", align_corners=False)  # [B*S, D, N, K]
        corr = torch.einsum("bdnk,bnd->bnk", sampled, descriptors.reshape(b * s, n, d))
        out.append(corr.reshape(b, s, n, k))
    return torch.cat(out, dim=-1) * scale


def match_probabilities(corr: torch.Tensor, levels: int, temperature: float) -> torch.Tensor:
    """[B, S, N, levels * K] similarities -> the same shape, softmax(similarity / temperature) per level:
    where the descriptor matches, as a bump over the neighbourhood whatever the similarities' scale."""
    return torch.softmax(corr.unflatten(-1, (levels, -1)) / temperature, dim=-1).flatten(-2)


def expected_offsets(probabilities: torch.Tensor, levels: int, radius: int, stride: int = STRIDE) -> torch.Tensor:
    """[B, S, N, levels * (2r+1)^2] match probabilities -> [B, S, N, levels, 2]: per level, the mean
    (dx, dy) in input pixels of the neighbourhood's cells weighted by them, the displacement that the
    level's best match asks for."""
    offsets = neighbourhood_offsets(radius, probabilities.device, probabilities.dtype)
    cells = stride * 2.0 ** torch.arange(levels, device=probabilities.device, dtype=probabilities.dtype)
    return (probabilities.unflatten(-1, (levels, -1)) @ offsets) * cells[:, None]
