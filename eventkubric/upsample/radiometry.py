"""Tone mapping between linear HDR radiance and the [0,1] display-like domain RIFE was trained on.

RIFE learned its flows on 8-bit video, so it sees a tone-mapped copy of each frame pair, never the linear
frames themselves. The mapping is a log curve, y = log(1 + x/s) / log(1 + w/s), with one curve per pair (so
brightness constancy between the two frames is kept): the white point w is the pair's 99.5th percentile and
the knee s a quarter of its median, so mid-tones are spread over the range whatever the exposure, and a
small specular highlight can neither set the white point nor push the rest of the image to black. Values
above w map above 1; they are clipped only for the network input. The curve's inverse is well conditioned
everywhere (dy is a relative radiance change of about dy * log(1 + w/s)), which matters when a tone-domain
correction is carried back to radiance, because the events stage works on log radiance.
"""

from __future__ import annotations

import torch

WHITE_QUANTILE = 0.995
KNEE_OF_MEDIAN = 0.25
MIN_CONTRAST = 8.0  # the knee is at most white / MIN_CONTRAST, so a flat image still gets a curve
MIN_LEVEL = 1e-6
MAX_QUANTILE_VALUES = 1 << 20  # torch.quantile's input limit; a strided subsample is plenty


def pair_levels(*frames: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """(knee, white) per batch item, [B,1,1,1] each, over all channel values of the given frames."""
    values = torch.cat([f.reshape(f.shape[0], -1) for f in frames], dim=1)
    if values.shape[1] > MAX_QUANTILE_VALUES:
        values = values[:, :: values.shape[1] // MAX_QUANTILE_VALUES + 1]
    levels = torch.quantile(values, torch.tensor([0.5, WHITE_QUANTILE], device=values.device), dim=1)
    white = levels[1].clamp_min(MIN_LEVEL)
    knee = torch.minimum(levels[0] * KNEE_OF_MEDIAN, white / MIN_CONTRAST).clamp_min(MIN_LEVEL)
    return knee.view(-1, 1, 1, 1), white.view(-1, 1, 1, 1)


class LogToneMap:
    """One pair's curve; `forward` maps radiance to the tone domain (unclipped), `inverse` maps back."""

    def __init__(self, *frames: torch.Tensor):
        self.knee, white = pair_levels(*frames)
        self.norm = torch.log1p(white / self.knee)

    def forward(self, radiance: torch.Tensor) -> torch.Tensor:
        return torch.log1p(radiance.clamp_min(0) / self.knee) / self.norm

    def inverse(self, tone: torch.Tensor) -> torch.Tensor:
        return (torch.expm1(tone * self.norm) * self.knee).clamp_min(0)

    def network_input(self, radiance: torch.Tensor) -> torch.Tensor:
        return self.forward(radiance).clamp(0, 1)
