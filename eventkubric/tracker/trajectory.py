"""Smooth paths: a window's estimates replaced by their least-squares polynomial in time.

Each step's match on events is noisy (at 64x64 the tiny tracker's first step lands 1.9 px off where the
point moved 1.0 px), while a rigid object or the camera moves smoothly over the steps of a window.
Fitting every track's estimates with a polynomial of low degree averages that noise over the window and
keeps the motion; the fit is differentiable, so training still reaches every estimate. A track whose
query lies in the window is held to pass through its query point there.
"""

from __future__ import annotations

import torch

# keeps the normal equations solvable where a window holds fewer steps than coefficients; solved in
# float64, where it moves a well-posed fit by < 1e-6 px and leaves an ill-posed one's null space at zero
RIDGE = 1e-9


def fit_paths(coords: torch.Tensor, query_step: torch.Tensor, query_xy: torch.Tensor, start: int,
              last_step: int, degree: int) -> torch.Tensor:
    """coords [B, S, N, 2] of the window starting at step `start` -> the same, each track's steps from
    its query on replaced by the degree-`degree` polynomial fitted to them (steps past `last_step`, the
    clip's padding, take no part in the fit; the query step, where an anchored path is its query point,
    adds nothing to it). query_step [B, N] (absolute), query_xy [B, N, 2]."""
    dtype = coords.dtype
    coords, query_xy = coords.double(), query_xy.double()
    b, s, n, _ = coords.shape
    steps = torch.arange(start, start + s, device=coords.device, dtype=coords.dtype)[None, :, None]  # [1,S,1]
    q = query_step.to(coords.dtype)[:, None, :]  # [B, 1, N]
    anchored = (q >= start) & (q < start + s)  # the query point is one of this window's steps
    weight = ((steps >= q) & (steps <= last_step)).to(coords.dtype)  # [B, S, N]
    origin = torch.where(anchored, q, torch.full_like(q, start + (s - 1) / 2))
    tau = (steps - origin) / s  # [B, S, N]
    powers = [torch.where(anchored, torch.zeros_like(tau), torch.ones_like(tau))]  # intercept: free paths only
    powers += [tau ** k for k in range(1, degree + 1)]
    basis = torch.stack(powers, dim=-1)  # [B, S, N, K]
    anchor = torch.where(anchored[..., None], query_xy[:, None], torch.zeros_like(query_xy[:, None]))
    target = coords - anchor  # [B, S, N, 2]
    a = basis.permute(0, 2, 1, 3)  # [B, N, S, K]
    w = weight.permute(0, 2, 1)[..., None]  # [B, N, S, 1]
    normal = a.transpose(-1, -2) @ (w * a) + RIDGE * torch.eye(a.shape[-1], device=a.device, dtype=a.dtype)
    beta = torch.linalg.solve(normal, a.transpose(-1, -2) @ (w * target.permute(0, 2, 1, 3)))  # [B, N, K, 2]
    fitted = (a @ beta).permute(0, 2, 1, 3) + anchor
    return torch.where(weight[..., None] > 0, fitted, coords).to(dtype)
