"""Depth-aware forward splatting: move every pixel of a frame along a fraction of its rendered flow.

Forward (not backward) warping is used because the rendered flow is given at the source pixels: a pixel p
of frame k lands at p + s * F(p) at fraction s of the interval. Each pixel is splatted bilinearly onto its
four neighbours; where several surfaces land on one target pixel, only those within their depth slack of
the nearest one contribute (a soft z-buffer), so a foreground object correctly hides what it moves over.

The slack is per source pixel: a relative part (the surface moving in depth over the interval) plus the
surface's own depth change per pixel, taken on the smoother side of each axis. A fixed relative slack of
1 % made grazing surfaces (the floor far away, rounded silhouettes: ~6 % of pixels) occlude themselves,
while the one-sided slope never spans a depth jump at a silhouette.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

RELATIVE_SLACK = 0.01  # a surface's depth may change by this fraction over one interval
SLOPE_SLACK = 1.5  # ... plus this many times its depth change per pixel (a splat spans about a pixel)
MAX_SLOPE_SLACK = 0.1  # relative cap, for one-pixel-wide slivers whose both sides are jumps
MIN_COVERAGE = 0.05  # summed splat weight below this is treated as a hole
HALF_COVERAGE = 0.5  # a surface covering less of a pixel than this does not hide a larger one behind it


@dataclass
class Splat:
    """A frame moved to time t: colour, nearest depth, its slack and a mask of pixels that got a surface."""

    image: torch.Tensor  # [H,W,C]
    depth: torch.Tensor  # [H,W], inf where nothing landed
    slack: torch.Tensor  # [H,W], depth slack of the surface that landed (inf where nothing did)
    covered: torch.Tensor  # [H,W] bool


def _one_sided_slope(depth: torch.Tensor, dim: int) -> torch.Tensor:
    """|depth change| to the nearer-in-depth neighbour along `dim` (inf at a jump on both sides)."""
    diff = (depth.narrow(dim, 1, depth.shape[dim] - 1) - depth.narrow(dim, 0, depth.shape[dim] - 1)).abs()
    diff = torch.nan_to_num(diff, nan=float("inf"))
    pad = [0, 0, 0, 0]
    pad_before, pad_after = list(pad), list(pad)
    index = 2 * (1 - dim)  # F.pad order: last dim first
    pad_before[index], pad_after[index + 1] = 1, 1
    before = torch.nn.functional.pad(diff[None], pad_before, value=float("inf"))[0]
    after = torch.nn.functional.pad(diff[None], pad_after, value=float("inf"))[0]
    return torch.minimum(before, after)


def depth_slack(depth: torch.Tensor) -> torch.Tensor:
    """[H,W] how much farther than the nearest surface a splat may be and still count as that surface."""
    slope = _one_sided_slope(depth, 0) + _one_sided_slope(depth, 1)
    return RELATIVE_SLACK * depth + torch.minimum(SLOPE_SLACK * slope, MAX_SLOPE_SLACK * depth)


def _on_surface(src_depth: torch.Tensor, src_slack: torch.Tensor, surface: torch.Tensor) -> torch.Tensor:
    return (src_depth <= surface) | (src_depth - src_slack <= surface)


def _nearest(target: torch.Tensor, src_depth: torch.Tensor, size: int) -> torch.Tensor:
    nearest = torch.full((size,), float("inf"), device=src_depth.device, dtype=src_depth.dtype)
    return nearest.scatter_reduce_(0, target, src_depth, reduce="amin")


def _visible_surface(target: torch.Tensor, weight: torch.Tensor, src_depth: torch.Tensor,
                     src_slack: torch.Tensor, size: int) -> tuple[torch.Tensor, torch.Tensor]:
    """Per target pixel, the depth of the surface seen at its centre; per splat, whether it is on it.

    The nearest surface that lands there, unless it covers less than half of the pixel (its summed splat
    weight) and the surface behind it covers more: a silhouette pixel's bilinear footprint spills a
    fraction of its weight onto the pixel beside it, and a plain z-buffer then let that sliver hide the
    background (dilating every foreground object by up to a pixel) or, with too little weight to count
    as covered, punch a hole.
    """
    nearest = _nearest(target, src_depth, size)
    front = _on_surface(src_depth, src_slack, nearest[target])
    front_weight = torch.zeros(size, device=weight.device, dtype=weight.dtype).index_add_(0, target, weight * front)
    behind = _nearest(target, torch.where(front, torch.full_like(src_depth, float("inf")), src_depth), size)
    behind_on = ~front & _on_surface(src_depth, src_slack, behind[target])
    behind_weight = torch.zeros(size, device=weight.device, dtype=weight.dtype).index_add_(0, target,
                                                                                          weight * behind_on)
    sliver = (front_weight < HALF_COVERAGE) & (behind_weight > front_weight)
    return torch.where(sliver, behind, nearest), torch.where(sliver[target], behind_on, front)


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
    slack = depth_slack(depth)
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
    src_slack = slack.reshape(-1).repeat(4)
    src_depth = torch.where(weight > 0, src_depth, torch.full_like(src_depth, float("inf")))
    nearest, visible = _visible_surface(target, weight, src_depth, src_slack, h * w)
    weight = torch.where(visible, weight, torch.zeros_like(weight))
    total = torch.zeros(h * w, device=image.device, dtype=image.dtype).index_add_(0, target, weight)
    values = torch.cat([image.reshape(-1, c).repeat(4, 1), torch.nan_to_num(src_slack, posinf=0.0)[:, None]], 1)
    colour = torch.zeros(h * w, c + 1, device=image.device, dtype=image.dtype)
    colour.index_add_(0, target, values * weight[:, None])
    covered = total > MIN_COVERAGE
    colour = colour / total.clamp_min(MIN_COVERAGE)[:, None]
    surface_slack = torch.where(covered & torch.isfinite(nearest), colour[:, c], torch.full_like(total, float("inf")))
    return Splat(colour[:, :c].view(h, w, c), nearest.view(h, w), surface_slack.view(h, w), covered.view(h, w))


def nearer(a: Splat, b: Splat) -> tuple[torch.Tensor, torch.Tensor]:
    """Where only `a` holds the visible surface, and where only `b` does (neither: both, or a hole)."""
    only_a = a.covered & (~b.covered | (a.depth + a.slack < b.depth))
    only_b = b.covered & (~a.covered | (b.depth + b.slack < a.depth))
    return only_a, only_b
