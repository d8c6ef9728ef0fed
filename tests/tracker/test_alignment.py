"""Feature-metric Lucas-Kanade (tracker/alignment.align): a patch of a smooth feature map moved by a known
sub-pixel or several-pixel shift is found again, and a patch without texture stays where it is."""

from __future__ import annotations

import pytest
import torch
import torch.nn.functional as F

from eventkubric.tracker.alignment import align, templates
from eventkubric.tracker.encoder import feature_pyramid

SIZE, DIM = 48, 8


def smooth_map(seed: int = 0) -> torch.Tensor:
    """[1, 1, DIM, SIZE, SIZE] features: white noise blurred to blobs a few pixels wide."""
    noise = torch.randn(1, DIM, SIZE, SIZE, generator=torch.Generator().manual_seed(seed), dtype=torch.float64)
    kernel = torch.exp(-torch.arange(-6, 7, dtype=torch.float64) ** 2 / (2 * 2.0 ** 2))
    kernel = kernel / kernel.sum()
    blurred = F.conv2d(noise, kernel.view(1, 1, 1, -1).expand(DIM, 1, 1, -1), padding=(0, 6), groups=DIM)
    blurred = F.conv2d(blurred, kernel.view(1, 1, -1, 1).expand(DIM, 1, -1, 1), padding=(6, 0), groups=DIM)
    return blurred[:, None]


def shifted(fmap: torch.Tensor, dx: float, dy: float) -> torch.Tensor:
    """The map's content moved by (dx, dy) pixels: new(x) = old(x - d), bilinear."""
    ys, xs = torch.meshgrid(torch.arange(SIZE, dtype=fmap.dtype), torch.arange(SIZE, dtype=fmap.dtype), indexing="ij")
    grid = torch.stack([(xs - dx + 0.5) / SIZE * 2 - 1, (ys - dy + 0.5) / SIZE * 2 - 1], dim=-1)[None]
    return F.grid_sample(fmap[:, 0], grid, mode="bilinear", align_corners=False)[:, None]


def pyramid(fmap: torch.Tensor) -> list[torch.Tensor]:
    return [level[:, None] for level in feature_pyramid(fmap[:, 0], 3)]


POINTS = torch.tensor([[[[20.0, 22.0], [24.5, 18.0], [27.0, 27.0]]]], dtype=torch.float64)  # [1, 1, 3, 2]


@pytest.mark.parametrize("dx, dy", [(0.4, -0.3), (1.3, 0.8), (-3.5, 2.5)])
def test_a_known_shift_of_a_textured_map_is_recovered(dx, dy):
    before = smooth_map()
    template = templates(pyramid(before), POINTS, 1)
    found = align(pyramid(shifted(before, dx, dy)), POINTS.clone(), template, 1)
    expected = POINTS + torch.tensor([dx, dy], dtype=torch.float64)
    assert torch.allclose(found, expected, atol=0.1), (found - expected).abs().max()


def test_a_patch_without_texture_does_not_move():
    flat = torch.ones(1, 1, DIM, SIZE, SIZE, dtype=torch.float64)
    found = align(pyramid(flat), POINTS.clone(), templates(pyramid(flat), POINTS, 1), 1)
    assert torch.allclose(found, POINTS)


def test_the_lk_chained_start_follows_a_texture_moving_step_by_step(tiny_config):
    """`model.chain = "lk"`: each window step starts where the step before's patch aligns, so a map moving
    (1.3, -0.7) px per step is followed from the query, over steps a correlation's neighbourhood would not
    reach from the query's position."""
    from dataclasses import replace

    from eventkubric.tracker.variants import build_tracker

    model = build_tracker(replace(tiny_config.model, chain="lk", window=6)).double()
    step = torch.tensor([1.3, -0.7], dtype=torch.float64)
    before = smooth_map(1)
    maps = torch.cat([shifted(before, *(step * s).tolist()) for s in range(6)], dim=1)  # [1, 6, DIM, H, W]
    levels = [level.reshape(1, 6, *level.shape[1:]) for level in feature_pyramid(maps[0], 3)]
    start = POINTS[:, :1].expand(1, 6, 3, 2) - torch.tensor([4.0, -2.0], dtype=torch.float64)  # away from the edges
    found = model._chain(levels, start.clone(), None, 1.0, 0, 1, torch.zeros(1, 3, dtype=torch.long))
    expected = start + torch.arange(6, dtype=torch.float64)[None, :, None, None] * step
    assert torch.allclose(found, expected, atol=0.15), (found - expected).abs().max()
