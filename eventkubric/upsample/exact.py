"""`exact` interpolator: the renderer's exact flows and depths, resampled sharply, blended by visibility.

A frame interpolator from video guesses the motion; here it is rendered. For time t of an interval:
1. the flow from time t back to frame k is made by forward-splatting -t * F_k->k+1 along t * F_k->k+1 with
   the depth z-buffer (`splat.forward_splat`: occlusion at silhouettes, not at grazing surfaces), and the
   flow to frame k+1 likewise from -(1 - t) * F_k+1->k;
2. each keyframe is sampled at p + that flow with bicubic interpolation (clamped to the four nearest
   samples, so no ringing): splatting colours directly blurs by a t-dependent amount, which the event
   simulator sees as contrast flicker;
3. where both keyframes see the same surface the two samples are cross-faded by time, (1 - t) : t, which
   also carries shading, shadows and highlights linearly through the interval; where one is nearer it
   alone is used; where neither flow reaches (disocclusions that neither keyframe explains) the
   cross-fade of the two keyframes fills in.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np
import torch
import torch.nn.functional as F
from torch import Tensor

from eventkubric.config import UpsampleConfig
from eventkubric.upsample.interpolators import FramePair, resolve_device
from eventkubric.upsample.splat import forward_splat, nearer


def sample_sharp(image: Tensor, offset: Tensor) -> Tensor:
    """[H,W,C] `image` sampled at p + offset(p) [H,W,2]: bicubic, clamped to the bilinear neighbours' range."""
    h, w, _ = image.shape
    ys = torch.arange(h, device=image.device, dtype=image.dtype).view(h, 1)
    xs = torch.arange(w, device=image.device, dtype=image.dtype).view(1, w)
    gx = (xs + offset[..., 0]) * (2.0 / max(w - 1, 1)) - 1.0
    gy = (ys + offset[..., 1]) * (2.0 / max(h - 1, 1)) - 1.0
    grid = torch.stack((gx, gy), dim=-1)[None]
    chw = image.permute(2, 0, 1)[None]
    cubic = F.grid_sample(chw, grid, mode="bicubic", padding_mode="border", align_corners=True)
    corners = [F.grid_sample(chw, grid + torch.tensor([dx, dy], device=image.device, dtype=image.dtype)
                             * torch.tensor([1.0 / max(w - 1, 1), 1.0 / max(h - 1, 1)], device=image.device,
                                            dtype=image.dtype),
                             mode="nearest", padding_mode="border", align_corners=True)
               for dx in (-1, 1) for dy in (-1, 1)]
    low, high = torch.stack(corners).amin(0), torch.stack(corners).amax(0)
    return torch.minimum(torch.maximum(cubic, low), high)[0].permute(1, 2, 0)


class ExactFlowInterpolator:
    needs_depth = True

    def __init__(self, cfg: UpsampleConfig):
        self.device = resolve_device(cfg.device)

    @torch.no_grad()
    def __call__(self, pair: FramePair, fractions: Sequence[float]) -> np.ndarray:
        def tensor(array: np.ndarray) -> Tensor:
            return torch.from_numpy(np.ascontiguousarray(array, dtype=np.float32)).to(self.device)

        img0, img1 = tensor(pair.radiance0), tensor(pair.radiance1)
        flow0, flow1 = tensor(pair.forward_flow0), tensor(pair.backward_flow1)
        depth0, depth1 = tensor(pair.depth0), tensor(pair.depth1)
        out = []
        for t in fractions:
            a = forward_splat(-t * flow0, flow0, depth0, t)  # image = flow from time t back to frame k
            b = forward_splat(-(1 - t) * flow1, flow1, depth1, 1 - t)
            sample0, sample1 = sample_sharp(img0, a.image), sample_sharp(img1, b.image)
            use_a, use_b = nearer(a, b)
            both = a.covered & b.covered & ~use_a & ~use_b
            crossfade = (1 - t) * img0 + t * img1
            frame = torch.where(both[..., None], (1 - t) * sample0 + t * sample1, crossfade)
            frame = torch.where(use_a[..., None], sample0, torch.where(use_b[..., None], sample1, frame))
            out.append(frame.cpu().numpy())
        return np.stack(out)
