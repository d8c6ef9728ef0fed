"""CNN encoders from C-channel event stacks to stride-4 feature maps, and the average-pooled pyramid.

Two encoders: `LocalEncoder` (the default) sees a bounded neighbourhood and normalises each pixel's
feature vector on its own, so a feature describes the patch under it wherever the patch is; `WideEncoder`
(instance norms over the whole map and a stride-8 branch) is the earlier design, kept for the ablation in
docs/tracker.md: at 64x64 every one of its cells depends on the whole input, so an image shifted by a
few pixels changes every feature and nothing matches.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

STRIDE = 4


class ChannelNorm(nn.Module):
    """Layer norm over the channels of each pixel alone: normalises without reading other places.

    Written out rather than as nn.LayerNorm on a permuted map: that form crashed the process in its first
    backward pass (glibc "double free or corruption") at feature_stride 2 and 4 on 64x64 inputs with the
    pinned torch CPU build; this one does not (tests/tracker/test_model.py).
    """

    def __init__(self, channels: int, eps: float = 1e-5) -> None:
        super().__init__()
        self.weight = nn.Parameter(torch.ones(channels))
        self.bias = nn.Parameter(torch.zeros(channels))
        self.eps = eps

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        mean = x.mean(dim=1, keepdim=True)
        var = (x - mean).pow(2).mean(dim=1, keepdim=True)
        return (x - mean) * torch.rsqrt(var + self.eps) * self.weight[:, None, None] + self.bias[:, None, None]


class ProjectedResidualBlock(nn.Module):
    """Two 3x3 convolutions with a norm (instance norm unless given), ReLU after the sum; a 1x1 projection
    on the skip whenever the shape changes (ETAP's own block is etap_blocks.EtapResidualBlock)."""

    def __init__(self, in_ch: int, out_ch: int, stride: int = 1,
                 norm: type[nn.Module] = nn.InstanceNorm2d) -> None:
        super().__init__()
        self.conv1 = nn.Conv2d(in_ch, out_ch, 3, stride=stride, padding=1)
        self.conv2 = nn.Conv2d(out_ch, out_ch, 3, padding=1)
        self.norm1 = norm(out_ch)
        self.norm2 = norm(out_ch)
        self.skip = (nn.Identity() if stride == 1 and in_ch == out_ch
                     else nn.Conv2d(in_ch, out_ch, 1, stride=stride))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        y = F.relu(self.norm1(self.conv1(x)))
        y = self.norm2(self.conv2(y))
        return F.relu(y + self.skip(x))


class WideEncoder(nn.Module):
    """[B, C, H, W] -> [B, feature_dim, ceil(H/4), ceil(W/4)].

    Stem at stride 2, a stage at stride 4 and one at stride 8 whose output is upsampled and fused with the
    stride-4 stage, so the features see a wide context but keep stride-4 resolution.
    """

    def __init__(self, in_channels: int, width: int, feature_dim: int) -> None:
        super().__init__()
        w1, w2, w3 = width, width * 3 // 2, width * 2
        self.stem = nn.Sequential(nn.Conv2d(in_channels, w1, 7, stride=2, padding=3),
                                  nn.InstanceNorm2d(w1), nn.ReLU())
        self.stage1 = nn.Sequential(ProjectedResidualBlock(w1, w1), ProjectedResidualBlock(w1, w1))
        self.stage2 = nn.Sequential(ProjectedResidualBlock(w1, w2, stride=2), ProjectedResidualBlock(w2, w2))
        self.stage3 = nn.Sequential(ProjectedResidualBlock(w2, w3, stride=2), ProjectedResidualBlock(w3, w3))
        self.fuse = nn.Sequential(nn.Conv2d(w2 + w3, w3, 3, padding=1), nn.InstanceNorm2d(w3), nn.ReLU(),
                                  nn.Conv2d(w3, feature_dim, 1))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        s4 = self.stage2(self.stage1(self.stem(x)))
        s8 = self.stage3(s4)
        up = F.interpolate(s8, size=s4.shape[-2:], mode="bilinear", align_corners=False)
        return self.fuse(torch.cat([s4, up], dim=1))


class LocalEncoder(nn.Module):
    """[B, C, H, W] -> [B, feature_dim, ceil(H/s), ceil(W/s)] at stride s in (1, 2, 4): a 3x3 stem and
    two residual stages with per-pixel norms, each stage halving the map while the stride asks for it.
    A cell sees 21 px at stride 4 (13 at stride 2, 9 at stride 1), and no statistic of the whole map."""

    def __init__(self, in_channels: int, width: int, feature_dim: int, stride: int = STRIDE) -> None:
        super().__init__()
        w1, w2 = width, width * 2
        self.stem = nn.Sequential(nn.Conv2d(in_channels, w1, 3, padding=1), ChannelNorm(w1), nn.ReLU())
        self.stage1 = ProjectedResidualBlock(w1, w2, stride=2 if stride >= 2 else 1, norm=ChannelNorm)
        self.stage2 = ProjectedResidualBlock(w2, w2, stride=2 if stride >= 4 else 1, norm=ChannelNorm)
        self.head = nn.Conv2d(w2, feature_dim, 1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.head(self.stage2(self.stage1(self.stem(x))))



def feature_pyramid(fmaps: torch.Tensor, levels: int) -> list[torch.Tensor]:
    """Level 0 is the stride-4 map; each further level halves it by 2x2 average pooling."""
    pyramid = [fmaps]
    for _ in range(levels - 1):
        pyramid.append(F.avg_pool2d(pyramid[-1], 2, ceil_mode=True))
    return pyramid
