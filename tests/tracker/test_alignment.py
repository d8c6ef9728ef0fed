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


def moving_texture(step: torch.Tensor, steps: int = 6) -> list[torch.Tensor]:
    """The pyramid [1, steps, DIM, h, w] per level of a smooth map moving by `step` px per step."""
    before = smooth_map(1)
    maps = torch.cat([shifted(before, *(step * s).tolist()) for s in range(steps)], dim=1)
    return [level.reshape(1, steps, *level.shape[1:]) for level in feature_pyramid(maps[0], 3)]


def chained(tiny_config, chain: str, levels: list[torch.Tensor], start: torch.Tensor,
            inputs: list[torch.Tensor] | None = None) -> torch.Tensor:
    """`model._chain` of the tiny model with `chain`, matching each track's descriptor at step 0 (cosines);
    `inputs`: what its Lucas-Kanade aligns instead of `levels` (model.align_on = "input")."""
    from dataclasses import replace

    from eventkubric.tracker.feature_sampling import sample_features, similarity_inputs
    from eventkubric.tracker.variants import build_tracker

    steps, tracks = start.shape[1:3]
    model = build_tracker(replace(tiny_config.model, chain=chain, window=steps)).double()
    query = sample_features(levels[0][:, :1], start[:, :1], 1).expand(1, steps, tracks, -1)
    levels, template, scale = similarity_inputs(levels, query, True)
    return model._chain(levels, start.clone(), template, scale, 0, 1, torch.zeros(1, tracks, dtype=torch.long), inputs)


STEP = torch.tensor([1.3, -0.7], dtype=torch.float64)
START = POINTS[:, :1].expand(1, 6, 3, 2) - torch.tensor([4.0, -2.0], dtype=torch.float64)  # away from the edges
EXPECTED = START + torch.arange(6, dtype=torch.float64)[None, :, None, None] * STEP


def test_the_lk_chained_start_follows_a_texture_moving_step_by_step(tiny_config):
    """`model.chain = "lk"`: each window step starts where the step before's patch aligns, so a map moving
    (1.3, -0.7) px per step is followed from the query, over steps a correlation's neighbourhood would not
    reach from the query's position."""
    found = chained(tiny_config, "lk", moving_texture(STEP), START)
    assert torch.allclose(found, EXPECTED, atol=0.15), (found - EXPECTED).abs().max()


def test_aligned_on_the_input_the_lk_start_follows_the_input_not_the_features(tiny_config):
    """`model.align_on = "input"`: the chained Lucas-Kanade reads `input_pyramid` of the event stacks (here
    a texture moving (1.3, -0.7) px per step in every channel) and ignores the features (here standing
    still), so it follows the input's motion from the query."""
    from eventkubric.tracker.alignment import INPUT, input_pyramid

    moving = torch.cat([level for level in moving_texture(STEP)[:1]], dim=0)  # [1, 6, DIM, H, W]
    representations = moving[:, :, :1].expand(1, 6, 10, SIZE, SIZE)
    still = [level[:, :1].expand_as(level) for level in moving_texture(STEP)]
    found = chained(tiny_config, "lk", still, START, input_pyramid(representations, INPUT.levels))
    assert torch.allclose(found, EXPECTED, atol=0.15), (found - EXPECTED).abs().max()
    unaware = chained(tiny_config, "lk", still, START)  # the features alone say nothing moved
    assert (unaware - START).abs().max() < 0.05


def test_the_combined_start_follows_the_texture_where_the_correlation_alone_lags(tiny_config):
    """`model.chain = "both"`: on a smooth map the query's cosine peak is broad, so the
    correlation's mean offset alone starts every step ~0.9 px behind; taking Lucas-Kanade's place where it
    matches the query better keeps within a third of a pixel."""
    levels = moving_texture(STEP)
    lagging = (chained(tiny_config, "softmax", levels, START) - EXPECTED).norm(dim=-1).max()
    combined = (chained(tiny_config, "both", levels, START) - EXPECTED).norm(dim=-1).max()
    assert lagging > 0.6 and combined < 0.35, (lagging, combined)


def test_the_combined_start_takes_whichever_place_matches_the_query_better(tiny_config):
    """One chained step from the same start: per track, "both" returns the "lk" or the "softmax" place,
    whichever has the larger cosine with the query's descriptor there."""
    from eventkubric.tracker.feature_sampling import sample_features

    levels = moving_texture(STEP, steps=2)
    start = torch.cat([START[:, :2], START[:, :2] + 7.0], dim=2)  # six tracks
    places = {chain: chained(tiny_config, chain, levels, start) for chain in ("lk", "softmax", "both")}
    unit = [torch.nn.functional.normalize(level, dim=2) for level in levels]
    query = torch.nn.functional.normalize(sample_features(levels[0][:, :1], start[:, :1], 1), dim=-1)
    score = {chain: (sample_features(unit[0][:, 1:], places[chain][:, 1:], 1) * query).sum(-1)
             for chain in ("lk", "softmax")}
    expected = torch.where((score["lk"] > score["softmax"])[..., None], places["lk"][:, 1:], places["softmax"][:, 1:])
    assert (places["lk"] - places["softmax"]).norm(dim=-1).max() > 0.3  # the two places differ
    assert torch.allclose(places["both"][:, 1:], expected)
