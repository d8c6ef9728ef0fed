"""Tone mapping between linear HDR radiance and the [0,1] display-like domain RIFE was trained on.

RIFE learned its flows on 8-bit video, so it sees a tone-mapped copy of each frame pair. The mapping is a
log curve, y = log(1 + x/s) / log(1 + w/s), with the white point w taken from the pair (both frames share
one curve, so brightness constancy between them is kept) and the knee s = w / KNEE_RATIO. It looks like a
gamma curve to the network, and, unlike a gamma or sRGB curve, its inverse is well conditioned everywhere:
dy corresponds to a relative radiance change of about dy * log(1 + w/s). That matters because the events
stage works on log radiance, where an additive error in a gamma domain would be amplified in dark regions.
Values above w map above 1; they are clipped only for the network input, never in the inverse.
"""

from __future__ import annotations

import torch

KNEE_RATIO = 64.0
WHITE_PERCENTILE = 0.999
MIN_WHITE = 1e-6


def white_point(*frames: torch.Tensor) -> torch.Tensor:
    """A robust maximum (99.9th percentile of all channel values) over the given [B,3,H,W] frames."""
    values = torch.cat([f.reshape(f.shape[0], -1) for f in frames], dim=1)
    if values.shape[1] > 1 << 20:  # quantile's size limit; a strided subsample is plenty for a percentile
        values = values[:, :: values.shape[1] // (1 << 20) + 1]
    return torch.quantile(values, WHITE_PERCENTILE, dim=1).clamp_min(MIN_WHITE).view(-1, 1, 1, 1)


class LogToneMap:
    """The pair's curve; `forward` maps radiance to the tone domain (unclipped), `inverse` maps back."""

    def __init__(self, white: torch.Tensor):
        self.knee = white / KNEE_RATIO
        self.norm = torch.log1p(white / self.knee)

    def forward(self, radiance: torch.Tensor) -> torch.Tensor:
        return torch.log1p(radiance.clamp_min(0) / self.knee) / self.norm

    def inverse(self, tone: torch.Tensor) -> torch.Tensor:
        return (torch.expm1(tone * self.norm) * self.knee).clamp_min(0)

    def network_input(self, radiance: torch.Tensor) -> torch.Tensor:
        return self.forward(radiance).clamp(0, 1)
