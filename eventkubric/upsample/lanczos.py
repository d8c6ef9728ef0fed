"""Sharp resampling of a keyframe between its pixels: Lanczos-3 at half-pixel steps, then cubic.

The `exact` interpolator samples each keyframe at p + (the flow from time t back to it), and midpoint RIFE
samples it along the network's motion (`backward_warp_sharp`, which replaced bilinear sampling there: its
blurred frames inside the interval made the network path's events come late). Every kernel blurs
a sample taken between pixels, by an amount that depends on where it falls, and the event simulator sees
that blur as contrast that dips and returns within each keyframe interval. Cubic interpolation straight
from the pixels (torch's bicubic, a = -0.75) blurs most half-way between them. Here each keyframe is first
oversampled 2x with Lanczos-3 (a 6-tap windowed sinc, near the ideal reconstruction; once per keyframe, at
fixed half-pixel phases, so separable and cheap), and the cubic then only bridges half-pixel gaps. Against
the dense render of `bench fidelity` this lowers the sub-frames' log-luminance error on every scene, at the
cost of one cubic sample per pixel as before (docs/upsample.md, "Resampling").
Samples are clamped to the range of their four nearest pixels, so the sinc's ringing never makes new
extrema (nor negative radiance) at edges.
"""

from __future__ import annotations

import numpy as np
import torch
import torch.nn.functional as F
from torch import Tensor

LOBES = 3
HALF_PIXEL_TAPS = tuple(range(1 - LOBES, LOBES + 1))  # samples i-2 .. i+3 make the value at i + 1/2


def _half_pixel_weights(dtype: torch.dtype, device: torch.device) -> Tensor:
    distance = 0.5 - torch.tensor(HALF_PIXEL_TAPS, dtype=torch.float64)
    weights = torch.sinc(distance) * torch.sinc(distance / LOBES)
    return (weights / weights.sum()).to(dtype=dtype, device=device)


def _oversample_axis(image: Tensor, dim: int) -> Tensor:
    """2n - 1 samples along `dim` (-2: rows, -1: columns) of [N,C,H,W]: the originals at even indices,
    Lanczos-3 half-pixel values between (the border repeated beyond the image)."""
    n, c, h, w = image.shape
    size = image.shape[dim]
    if size < 2:
        return image
    taps = len(HALF_PIXEL_TAPS)
    before, after = -HALF_PIXEL_TAPS[0], HALF_PIXEL_TAPS[-1]
    kernel = _half_pixel_weights(image.dtype, image.device).view(1, 1, *((1, taps) if dim == -1 else (taps, 1)))
    padding = (before, after, 0, 0) if dim == -1 else (0, 0, before, after)
    flat = F.pad(image.reshape(n * c, 1, h, w), padding, mode="replicate")
    half = F.conv2d(flat, kernel).narrow(dim, 0, size - 1)  # the value at i + 1/2 for i = 0 .. size - 2
    half = half.reshape(n, c, *half.shape[-2:])
    axis = image.ndim + dim
    interleaved = torch.stack([image.narrow(dim, 0, size - 1), half], axis + 1).flatten(axis, axis + 1)
    return torch.cat([interleaved, image.narrow(dim, size - 1, 1)], dim)


def oversample(image: Tensor) -> Tensor:
    """[N,C,2H-1,2W-1] `image` [N,C,H,W] at half-pixel spacing; the pixels themselves are kept exactly."""
    return _oversample_axis(_oversample_axis(image, -2), -1)


class OversampledFrames:
    """`oversample` of the last two keyframes, held by their arrays: every batch of an interval's sub-frames,
    and both intervals that a keyframe bounds, use one oversampling (the stream hands the same array on
    from one interval to the next). Frames must not be changed in place while they are held."""

    def __init__(self):
        self._held: list[tuple[np.ndarray, Tensor]] = []

    def __call__(self, array: np.ndarray, image: Tensor) -> Tensor:
        """The oversampling of `image`, the [1,C,H,W] tensor made from `array`."""
        for held, fine in self._held:
            if held is array:
                return fine
        fine = oversample(image)
        self._held = [*self._held[-1:], (array, fine)]
        return fine


def pixel_grid(x: Tensor, y: Tensor, h: int, w: int) -> Tensor:
    """Pixel positions [..., H,W] as grid_sample's [B,H,W,2] (align_corners=True)."""
    grid = torch.stack((x * (2.0 / max(w - 1, 1)) - 1.0, y * (2.0 / max(h - 1, 1)) - 1.0), dim=-1)
    return grid if grid.ndim == 4 else grid[None]


def nearest_corners(image: Tensor, x: Tensor, y: Tensor) -> Tensor:
    """[4,B,C,H,W] the pixels of `image` [1 or B,C,H,W] at floor(x, y) + {0,1}^2 (borders repeated)."""
    h, w = image.shape[-2:]
    x0, y0 = torch.floor(x), torch.floor(y)
    source = image.expand(x0.shape[0] if x0.ndim == 3 else 1, -1, -1, -1)
    return torch.stack([F.grid_sample(source, pixel_grid(x0 + dx, y0 + dy, h, w), mode="nearest",
                                      padding_mode="border", align_corners=True)
                        for dx in (0, 1) for dy in (0, 1)])


def warp_sharp(fine: Tensor, x: Tensor, y: Tensor, corners: Tensor) -> Tensor:
    """[B,C,H,W] the image whose `oversample` is `fine` [1 or B,C,2H-1,2W-1] at positions (x, y) [B or 1,H,W],
    by cubic interpolation, clamped to the range of `corners` (`nearest_corners` of the image there)."""
    batch = corners.shape[1]
    cubic = F.grid_sample(fine.expand(batch, -1, -1, -1), pixel_grid(2 * x, 2 * y, *fine.shape[-2:]),
                          mode="bicubic", padding_mode="border", align_corners=True)
    return torch.minimum(torch.maximum(cubic, corners.amin(0)), corners.amax(0))


def backward_warp_sharp(image: Tensor, fine: Tensor, flow: Tensor) -> Tensor:
    """[B,C,H,W] `image` [1,C,H,W] sampled at p + flow(p) ([B,2,H,W], pixels), sharply (`warp_sharp`;
    `fine` = `oversample(image)`): what `rife.backward_warp` does bilinearly."""
    h, w = image.shape[-2:]
    x = torch.arange(w, device=image.device, dtype=image.dtype).view(1, 1, w) + flow[:, 0]
    y = torch.arange(h, device=image.device, dtype=image.dtype).view(1, h, 1) + flow[:, 1]
    return warp_sharp(fine, x, y, nearest_corners(image, x, y))


def sample_sharp(image: Tensor, fine: Tensor, offset: Tensor, depth: Tensor, surface: Tensor,
                 slack: Tensor) -> tuple[Tensor, Tensor]:
    """[H,W,C] `image` sampled at p + offset(p) [H,W,2] (`warp_sharp`; `fine` = its `oversample`, [1,C,...]).

    Also returns where all four neighbours belong to the expected surface (their `depth` within `slack` of
    `surface`); elsewhere the sample would mix in an occluder and the caller keeps the z-buffered splat.
    """
    h, w, c = image.shape
    x = torch.arange(w, device=image.device, dtype=image.dtype).view(1, w) + offset[..., 0]
    y = torch.arange(h, device=image.device, dtype=image.dtype).view(h, 1) + offset[..., 1]
    corners = nearest_corners(torch.cat([image, depth[..., None]], -1).permute(2, 0, 1)[None], x, y)[:, 0]
    sharp = warp_sharp(fine, x, y, corners[:, None, :c])[0]
    clean = ((corners[:, c] - surface).abs() <= slack).all(0)
    return sharp.permute(1, 2, 0), clean
