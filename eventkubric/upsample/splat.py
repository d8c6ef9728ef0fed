"""Depth-aware forward splatting: move every pixel of a frame along a fraction of its rendered flow.

Forward (not backward) warping is used because the rendered flow is given at the source pixels: a pixel p
of frame k lands at p + s * F(p) at fraction s of the interval. Each pixel is splatted bilinearly onto its
four neighbours; where several surfaces land on one target pixel, only those within DEPTH_TOLERANCE of the
nearest one contribute (a soft z-buffer), so a foreground object correctly hides what it moves over.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

DEPTH_TOLERANCE = 0.01  # relative: surfaces within 1% of the nearest depth are the same surface
MIN_COVERAGE = 0.05  # summed splat weight below this is treated as a hole


@dataclass
class Splat:
    """A frame moved to time t: colour, nearest depth and a mask of pixels that received any surface."""

    image: torch.Tensor  # [H,W,C]
    depth: torch.Tensor  # [H,W], inf where nothing landed
    covered: torch.Tensor  # [H,W] bool


def forward_splat(image: torch.Tensor, flow: torch.Tensor, depth: torch.Tensor, fraction: float) -> Splat:
    """Splat [H,W,C] `image` to p + fraction * flow(p), nearer surfaces (smaller `depth`) winning."""
    h, w, c = image.shape
    ys, xs = torch.meshgrid(torch.arange(h, device=image.device), torch.arange(w, device=image.device),
                            indexing="ij")
    tx = xs + fraction * flow[..., 0]
    ty = ys + fraction * flow[..., 1]
    x0, y0 = torch.floor(tx), torch.floor(ty)
    fx, fy = tx - x0, ty - y0
    depth = torch.nan_to_num(depth, nan=float("inf"))
    targets, weights = [], []
    for dx, dy, wgt in ((0, 0, (1 - fx) * (1 - fy)), (1, 0, fx * (1 - fy)),
                        (0, 1, (1 - fx) * fy), (1, 1, fx * fy)):
        cx, cy = x0 + dx, y0 + dy
        inside = (cx >= 0) & (cx < w) & (cy >= 0) & (cy < h) & (wgt > 0)
        targets.append(torch.where(inside, cy * w + cx, torch.zeros_like(cx)).long().reshape(-1))
        weights.append(torch.where(inside, wgt, torch.zeros_like(wgt)).reshape(-1))
    target = torch.cat(targets)
    weight = torch.cat(weights)
    src_depth = depth.reshape(-1).repeat(4)
    src_depth = torch.where(weight > 0, src_depth, torch.full_like(src_depth, float("inf")))
    nearest = torch.full((h * w,), float("inf"), device=image.device, dtype=depth.dtype)
    nearest.scatter_reduce_(0, target, src_depth, reduce="amin")
    same_surface = src_depth <= nearest[target] * (1 + DEPTH_TOLERANCE)
    weight = torch.where(same_surface, weight, torch.zeros_like(weight))
    total = torch.zeros(h * w, device=image.device, dtype=image.dtype).index_add_(0, target, weight)
    colour = torch.zeros(h * w, c, device=image.device, dtype=image.dtype)
    colour.index_add_(0, target, image.reshape(-1, c).repeat(4, 1) * weight[:, None])
    covered = total > MIN_COVERAGE
    colour = colour / total.clamp_min(MIN_COVERAGE)[:, None]
    return Splat(colour.view(h, w, c), nearest.view(h, w), covered.view(h, w))
