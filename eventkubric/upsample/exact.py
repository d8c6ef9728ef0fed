"""`exact` interpolator: the renderer's exact flows and depths, resampled sharply, blended by visibility.

A frame interpolator from video guesses the motion; here it is rendered. For time t of an interval:
1. the flow from time t back to frame k is made by forward-splatting -t * F_k->k+1 along t * F_k->k+1 with
   the depth z-buffer (`splat.forward_splat`: occlusion at silhouettes, not at grazing surfaces), and the
   flow to frame k+1 likewise from -(1 - t) * F_k+1->k;
2. each keyframe is sampled at p + that flow, sharply (`lanczos.sample_sharp`: Lanczos-3 at half-pixel
   steps, then cubic, clamped to the four nearest samples, so no ringing): splatting colours directly
   blurs by a t-dependent amount, which the event simulator sees as contrast flicker. Next to an
   occluder (a neighbour of the sample lies on another surface) the z-buffered colour splat is used
   instead, so no foreground bleeds into the background;
3. where both keyframes see the same surface the two samples are cross-faded by time, (1 - t) : t, which
   also carries shading, shadows and highlights linearly through the interval; where one is nearer it
   alone is used, unless the other keyframe contradicts it (it saw something farther where that surface
   would have been at its own time: a silhouette pixel, `contradicted`); where neither flow reaches
   (disocclusions that neither keyframe explains) the cross-fade of the two keyframes fills in;
4. where a pixel moves less than a pixel over the interval the result is blended into the plain
   cross-fade (`warp_weight`), which the bench shows closer to the dense render there.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np
import torch
import torch.nn.functional as F
from torch import Tensor

from eventkubric.config.devices import torch_device
from eventkubric.config.settings import UpsampleConfig
from eventkubric.upsample.interpolators import FramePair
from eventkubric.upsample.lanczos import OversampledFrames, pixel_grid, sample_sharp
from eventkubric.upsample.splat import Splat, forward_splat, nearer

SAME_SURFACE_DEPTH_CHANGE = 0.1  # relative; a larger change between the keyframes is another surface
CROSSFADE_MAX_PX = 0.5  # pixels moving at most this far over the interval take the cross-fade ...
WARP_MIN_PX = 1.0  # ... and from this far the warp (`bench fidelity`: see docs/upsample.md)


def depth_change(depth: Tensor, flow: Tensor, other_depth: Tensor) -> Tensor:
    """[H,W] how much each pixel's surface moves in depth over the interval: the other keyframe's depth
    where the flow takes it, minus its own; 0 where that depth is another surface (occluded there).

    The two keyframes' splats meet at time t; compared at their own keyframes' depths, a surface coming
    towards the camera by more than the z-buffer's slack (a thrown object: 1.7 % per 1/48 s) looked
    nearer in the later keyframe and won alone, a jump at the first sub-frame.
    """
    there, _ = depth_at(other_depth, flow)
    change = there - depth
    same_surface = torch.isfinite(change) & (change.abs() <= SAME_SURFACE_DEPTH_CHANGE * depth)
    return torch.where(same_surface, change, torch.zeros_like(change))


def depth_at(depth: Tensor, offset: Tensor) -> tuple[Tensor, Tensor]:
    """[H,W] `depth` at p + offset(p) (nearest pixel, borders repeated), and where that lies in the image."""
    h, w = depth.shape
    x = torch.arange(w, device=depth.device, dtype=depth.dtype).view(1, w) + offset[..., 0]
    y = torch.arange(h, device=depth.device, dtype=depth.dtype).view(h, 1) + offset[..., 1]
    there = F.grid_sample(depth[None, None], pixel_grid(x, y, h, w), mode="nearest",
                          padding_mode="border", align_corners=True)[0, 0]
    return there, (x >= 0) & (x <= w - 1) & (y >= 0) & (y <= h - 1)


def contradicted(splat: Splat, to_other: Tensor, other_depth: Tensor) -> Tensor:
    """[H,W] where the other keyframe saw something clearly farther (another surface) at the place this
    splat's surface takes at the other keyframe's time (p + `to_other`): the surface was not there then.

    A silhouette pixel carries its foreground's depth and flow, but part of its colour is background;
    moved back a fraction of a pixel it can land on a pixel the other keyframe sees as background, win the
    z-test there alone, and make the stream jump by up to 1.9 in log luminance at the keyframe itself
    (docs/upsample.md, "The keyframe jump").
    """
    there, inside = depth_at(other_depth, to_other)
    return inside & (there > splat.depth * (1 + SAME_SURFACE_DEPTH_CHANGE))


def warp_weight(forward_flow: Tensor, backward_flow: Tensor) -> Tensor:
    """[H,W] share of the warp (the rest is the cross-fade): 0 where the pixel moves <= CROSSFADE_MAX_PX
    over the interval (either flow at it), 1 from WARP_MIN_PX, linear in between.

    At sub-pixel motion both keyframes' values at the pixel bracket the in-between ones and their
    cross-fade is closer to the dense render than resampling: the render's pixel filter is not
    band-limited, and its sampling noise stays in screen space, where the warp would move it.
    """
    motion = torch.maximum(forward_flow.norm(dim=-1), backward_flow.norm(dim=-1))
    return ((motion - CROSSFADE_MAX_PX) / (WARP_MIN_PX - CROSSFADE_MAX_PX)).clamp(0.0, 1.0)


class ExactFlowInterpolator:
    needs_depth = True

    def __init__(self, cfg: UpsampleConfig):
        self.device = torch_device(cfg.device, "upsample.device")
        self._oversampled = OversampledFrames()

    @torch.no_grad()
    def __call__(self, pair: FramePair, fractions: Sequence[float]) -> np.ndarray:
        def tensor(array: np.ndarray) -> Tensor:
            return torch.from_numpy(np.ascontiguousarray(array, dtype=np.float32)).to(self.device)

        img0, img1 = tensor(pair.radiance0), tensor(pair.radiance1)
        flow0, flow1 = tensor(pair.forward_flow0), tensor(pair.backward_flow1)
        depth0, depth1 = tensor(pair.depth0), tensor(pair.depth1)
        change0, change1 = depth_change(depth0, flow0, depth1), depth_change(depth1, flow1, depth0)
        warp = warp_weight(flow0, flow1)
        fine0, fine1 = (self._oversampled(array, image.permute(2, 0, 1)[None])
                        for array, image in ((pair.radiance0, img0), (pair.radiance1, img1)))
        out = []
        for t in fractions:
            # every surface at its depth at time t, so the two keyframes' splats compare like with like
            depth0_t, depth1_t = depth0 + t * change0, depth1 + (1 - t) * change1
            # colour and each surface's flow over the interval, moved together through the z-buffer; from
            # time t the surface is -t (resp. -(1 - t)) of that flow back from its keyframe and the rest
            # on to the other one
            a = forward_splat(torch.cat([img0, flow0], -1), flow0, depth0_t, t)
            b = forward_splat(torch.cat([img1, flow1], -1), flow1, depth1_t, 1 - t)
            flow_a, flow_b = a.image[..., 3:5], b.image[..., 3:5]
            sample0 = self._resample(img0, fine0, depth0_t, a, -t * flow_a)
            sample1 = self._resample(img1, fine1, depth1_t, b, -(1 - t) * flow_b)
            use_a, use_b = nearer(a, b)
            # a surface wins alone only where the other keyframe does not contradict it
            use_a = use_a & ~(b.covered & contradicted(a, (1 - t) * flow_a, depth1))
            use_b = use_b & ~(a.covered & contradicted(b, t * flow_b, depth0))
            both = a.covered & b.covered & ~use_a & ~use_b
            crossfade = (1 - t) * img0 + t * img1
            frame = torch.where(both[..., None], (1 - t) * sample0 + t * sample1, crossfade)
            frame = torch.where(use_a[..., None], sample0, torch.where(use_b[..., None], sample1, frame))
            frame = crossfade + warp[..., None] * (frame - crossfade)
            out.append(frame.cpu().numpy())
        return np.stack(out)

    @staticmethod
    def _resample(image: Tensor, fine: Tensor, depth: Tensor, splat: Splat, offset: Tensor) -> Tensor:
        """The sharp sample at p + `offset` (back to the keyframe) where its neighbourhood is the splatted
        surface, else the splatted colour."""
        sharp, clean = sample_sharp(image, fine, offset, depth, splat.depth, splat.slack)
        return torch.where(clean[..., None], sharp, splat.image[..., :3])
