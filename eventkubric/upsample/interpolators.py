"""Interpolators behind one interface: frames at fractions t in (0,1) of an interval, in linear radiance.

- `rife` (the default before `exact.py`): the RIFE HDv3 network estimates flows and a fusion mask on a
  tone-mapped copy of the pair (see `radiometry`); those flows and that mask are applied to the LINEAR
  frames, so every output pixel is a convex combination of real radiance samples and stays linear radiance (exposure-equivariant,
  highlights above the tone curve's white point kept). Two modes:
  - `midpoint` (default): one network pass per interval, at t = 0.5, where the network is most accurate
    (with the published weights it degrades for t near 0 or 1: on a pure translation, about 0.6 px flow
    error at t = 0.05, 0.02-0.25 px at t = 0.25, under 0.1 px at t = 0.5). The motion
    V = F_0.5->1 - F_0.5->0 and the visibility mask are carried along V to each t (`motion_at`), frame 0
    is sampled at -t V, frame 1 at (1 - t) V (sharply, `lanczos.backward_warp_sharp`: bilinear sampling
    blurred the frames inside the interval, so their events came late), and the two are weighted by time
    and visibility,
    (1-t) v0 : t (1-v0) (as in Super SloMo), or with `rife_blend = "time"` by time alone, (1-t) : t.
    Where the mask is not 0.5 on a pixel both frames see, the visibility weights move that pixel's
    cross-fade towards one end of the interval, and with it the change between the two frames' render
    noise, whose events then crowd the last (or first) tenth.
    The frames are exact at t = 0 and 1, smooth in t (no frame-to-frame flicker to turn into spurious
    events) and cost one network pass per interval instead of one per frame. The refinement U-Net's
    residual is a tone-domain correction for t = 0.5 only, so this mode does not use it.
  - `per_frame`: one pass per output frame at its own t, and the residual applied through the tone curve,
    out = inverse(forward(blend) + residual); the log curve makes it a bounded relative gain.
- `flow`: both frames forward-splatted to time t along the exact rendered flows (frame k with t * its
  forward flow, frame k+1 with (1 - t) * its backward flow) with a depth z-buffer; where both land, the
  nearer surface wins and equal depths are cross-faded; holes fall back to the cross-fade.
- `linear`: the cross-fade (1 - t) * I_k + t * I_{k+1}, the baseline.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import Protocol, Sequence

import numpy as np
import torch
from torch import Tensor

from eventkubric.config.devices import torch_device
from eventkubric.config.settings import UpsampleConfig
from eventkubric.upsample.lanczos import OversampledFrames, backward_warp_sharp
from eventkubric.upsample.radiometry import LogToneMap
from eventkubric.upsample.rife import RIFE, backward_warp
from eventkubric.upsample.splat import forward_splat, nearer


@dataclass
class FramePair:
    """One interval: radiance [H,W,3] of both ends, the flows between them [H,W,2], depths [H,W]."""

    radiance0: np.ndarray
    radiance1: np.ndarray
    forward_flow0: np.ndarray | None = None  # at frame k, pointing to frame k+1
    backward_flow1: np.ndarray | None = None  # at frame k+1, pointing to frame k
    depth0: np.ndarray | None = None
    depth1: np.ndarray | None = None


class Interpolator(Protocol):
    needs_depth: bool

    def __call__(self, pair: FramePair, fractions: Sequence[float]) -> np.ndarray:
        """[len(fractions),H,W,3] float32 linear radiance at the given fractions of the interval."""


def _tensor(array: np.ndarray, device: torch.device) -> Tensor:
    return torch.from_numpy(np.ascontiguousarray(array, dtype=np.float32)).to(device)


def _chw(array: np.ndarray, device: torch.device) -> Tensor:
    return _tensor(array, device).permute(2, 0, 1)[None]


def _hwc(batch: Tensor) -> np.ndarray:
    return batch.permute(0, 2, 3, 1).float().cpu().numpy()


class LinearInterpolator:
    needs_depth = False

    def __init__(self, cfg: UpsampleConfig):
        self.device = torch_device(cfg.device, "upsample.device")

    def __call__(self, pair: FramePair, fractions: Sequence[float]) -> np.ndarray:
        t = _tensor(np.asarray(fractions), self.device).view(-1, 1, 1, 1)
        return _hwc((1 - t) * _chw(pair.radiance0, self.device) + t * _chw(pair.radiance1, self.device))


class FlowInterpolator:
    needs_depth = True

    def __init__(self, cfg: UpsampleConfig):
        self.device = torch_device(cfg.device, "upsample.device")

    def __call__(self, pair: FramePair, fractions: Sequence[float]) -> np.ndarray:
        img0, img1 = _tensor(pair.radiance0, self.device), _tensor(pair.radiance1, self.device)
        flow0, flow1 = _tensor(pair.forward_flow0, self.device), _tensor(pair.backward_flow1, self.device)
        depth0, depth1 = _tensor(pair.depth0, self.device), _tensor(pair.depth1, self.device)
        out = []
        for t in fractions:
            a = forward_splat(img0, flow0, depth0, t)
            b = forward_splat(img1, flow1, depth1, 1 - t)
            blend = (1 - t) * a.image + t * b.image
            use_a, use_b = nearer(a, b)
            frame = torch.where(use_a[..., None], a.image, torch.where(use_b[..., None], b.image, blend))
            hole = ~(a.covered | b.covered)
            frame = torch.where(hole[..., None], (1 - t) * img0 + t * img1, frame)
            out.append(frame.cpu().numpy())
        return np.stack(out)


@functools.lru_cache(maxsize=2)
def _network(device: torch.device) -> RIFE:
    """The installed network, loaded once per process and device."""
    return RIFE.from_checkpoint(device=device)


def motion_at(motion: Tensor, dt: Tensor, iterations: int = 3) -> Tensor:
    """The interval's motion field [B,2,H,W], given on the mid-time grid, re-gridded to time 0.5 - dt.

    A surface at p at time t sits at p + dt * V at mid-time, V being its motion there, so the motion at p
    is the fixed point of V_t(p) = V(p + dt * V_t(p)); a few iterations converge for smooth motion.
    """
    moved = motion
    for _ in range(iterations):
        moved = backward_warp(motion, dt * moved)
    return moved


class RifeInterpolator:
    needs_depth = False

    def __init__(self, cfg: UpsampleConfig, net: RIFE | None = None):
        self.device = torch_device(cfg.device, "upsample.device")
        self.scale = cfg.rife_scale
        self.mode = cfg.rife_mode
        self.blend = cfg.rife_blend
        self.net = net or _network(self.device)
        self._midpoint: tuple[FramePair, Tensor, Tensor] | None = None  # pair, motion, visibility
        self._oversampled = OversampledFrames()

    @torch.no_grad()
    def __call__(self, pair: FramePair, fractions: Sequence[float]) -> np.ndarray:
        lin0, lin1 = _chw(pair.radiance0, self.device), _chw(pair.radiance1, self.device)
        t = _tensor(np.asarray(fractions), self.device).view(-1, 1, 1, 1)
        if self.mode == "per_frame":
            return _hwc(self._per_frame(lin0, lin1, t))
        return _hwc(self._from_midpoint(pair, lin0, lin1, t))

    def _per_frame(self, lin0: Tensor, lin1: Tensor, t: Tensor) -> Tensor:
        """One network pass per frame; the tone-domain residual applied through the tone curve."""
        curve = LogToneMap(lin0, lin1)
        b = t.shape[0]
        tone0 = curve.network_input(lin0).expand(b, -1, -1, -1)
        tone1 = curve.network_input(lin1).expand(b, -1, -1, -1)
        est = self.net.estimate(tone0, tone1, t.view(-1), self.scale)
        warped0 = backward_warp(lin0.expand(b, -1, -1, -1), est.flow[:, :2])
        warped1 = backward_warp(lin1.expand(b, -1, -1, -1), est.flow[:, 2:4])
        blend = warped0 * est.mask + warped1 * (1 - est.mask)
        return curve.inverse(curve.forward(blend) + est.residual)

    def _symmetric_midpoint(self, lin0: Tensor, lin1: Tensor) -> tuple[Tensor, Tensor]:
        """(motion V [1,2,H,W] from frame 0 to 1, visibility of frame 0 [1,1,H,W]) on the mid-time grid.

        The network runs (unrefined) at t = 0.5 on both input orders and the two answers are averaged,
        flows and mask logits alike: one order alone leans its mask towards one input (median 0.245 at
        t = 0.5 whichever frame comes first), a bias, not visibility, that made the frames lopsided in t.
        """
        curve = LogToneMap(lin0, lin1)
        tone0, tone1 = curve.network_input(lin0), curve.network_input(lin1)
        est = self.net.estimate(torch.cat((tone0, tone1)), torch.cat((tone1, tone0)), 0.5, self.scale,
                                refine=False)
        to0 = (est.flow[:1, :2] + est.flow[1:, 2:4]) / 2
        to1 = (est.flow[:1, 2:4] + est.flow[1:, :2]) / 2
        return to1 - to0, torch.sigmoid((est.mask_logit[:1] - est.mask_logit[1:]) / 2)

    def _from_midpoint(self, pair: FramePair, lin0: Tensor, lin1: Tensor, t: Tensor) -> Tensor:
        """One network pass (both orders) per interval at t = 0.5; every frame from its motion and visibility."""
        if self._midpoint is None or self._midpoint[0] is not pair:
            self._midpoint = (pair, *self._symmetric_midpoint(lin0, lin1))
        _, motion, visible = self._midpoint
        fine0, fine1 = self._oversampled(pair.radiance0, lin0), self._oversampled(pair.radiance1, lin1)
        b = t.shape[0]
        dt = 0.5 - t
        motion_t = motion_at(motion.expand(b, -1, -1, -1), dt)
        if self.blend == "time":
            weight0 = 1 - t
        else:
            visible0 = backward_warp(visible.expand(b, -1, -1, -1), dt * motion_t)
            weight0 = (1 - t) * visible0 / ((1 - t) * visible0 + t * (1 - visible0)).clamp_min(1e-12)
        warped0 = backward_warp_sharp(lin0, fine0, -t * motion_t)
        warped1 = backward_warp_sharp(lin1, fine1, (1 - t) * motion_t)
        return warped0 * weight0 + warped1 * (1 - weight0)
