"""The `exact` interpolator and the z-buffer under it, against analytic scenes with known in-betweens."""

import numpy as np
import pytest
import torch

from eventkubric.bench.gpu.sliding_square import SQUARE_DEPTH, sliding_square
from eventkubric.bench.interpolator_scores import doubled_pair, evaluate_interpolators
from eventkubric.config.settings import UpsampleConfig
from eventkubric.upsample.lanczos import oversample, sample_sharp
from eventkubric.upsample.registry import make_interpolator
from eventkubric.upsample.splat import forward_splat


@pytest.fixture(scope="module")
def scene_2x():
    return sliding_square(96, 96, 5, fps=96.0, background_velocity=(2.0, 0.5),
                          square_velocity=(-3.0, 2.0), square_size=32)


def test_exact_beats_flow_and_rife_on_the_sliding_square(scene_2x):
    scores = evaluate_interpolators(scene_2x, ("exact", "flow", "rife"))
    # log luminance (what the event simulator sees): sharper than the colour splat, which blurs
    assert scores["exact"]["log_luminance_mae"] < 0.9 * scores["flow"]["log_luminance_mae"]
    assert scores["exact"]["log_luminance_mae"] < 0.5 * scores["rife"]["log_luminance_mae"]
    assert scores["exact"]["psnr_db"] > scores["rife"]["psnr_db"] + 1.0


def test_exact_keeps_the_nearer_surface_and_the_keyframes(scene_2x):
    pair, truth = doubled_pair(scene_2x, 0)
    exact = make_interpolator("exact", UpsampleConfig())
    middle, start, end = exact(pair, [0.5, 0.0, 1.0])
    in_square = scene_2x["depth"][1] == SQUARE_DEPTH
    err = np.abs(np.log(middle + 1e-3) - np.log(truth + 1e-3)).mean(-1)
    assert err[in_square].mean() < 0.02
    assert np.allclose(start, pair.radiance0, atol=1e-5) and np.allclose(end, pair.radiance1, atol=1e-5)


def test_sharp_sampling_does_not_ring_past_its_neighbours():
    step = torch.zeros(8, 8, 1)
    step[:, 4:] = 1.0
    depth = torch.ones(8, 8)
    out, clean = sample_sharp(step, oversample(step.permute(2, 0, 1)[None]), torch.full((8, 8, 2), 0.3) * torch.tensor([1.0, 0.0]),
                              depth, depth, torch.full((8, 8), 0.01))
    assert clean.all()
    assert out.min() >= 0.0 and out.max() <= 1.0
    assert torch.allclose(out[:, :3], torch.zeros(8, 3, 1)) and torch.allclose(out[:, 5:], torch.ones(8, 3, 1))


def test_a_grazing_surface_does_not_occlude_itself():
    """Depth rising 5 % per pixel (a floor far away): half-pixel shifts average both neighbours, as for a
    flat surface; a fixed 1 % slack dropped the farther one and shifted the result by half a pixel."""
    h, w = 4, 16
    ramp = torch.arange(w, dtype=torch.float32).repeat(h, 1)
    depth = 10.0 * 1.05 ** ramp
    flow = torch.zeros(h, w, 2)
    flow[..., 0] = 1.0
    splat = forward_splat(ramp[..., None], flow, depth, 0.5)
    inner = splat.image[:, 2:-2, 0]
    assert torch.allclose(inner, ramp[:, 2:-2] - 0.5, atol=1e-4)


def test_a_depth_jump_still_occludes():
    h, w = 4, 12
    image = torch.zeros(h, w, 1)
    image[:, :6] = 1.0  # a near surface on the left moving right over a far one
    depth = torch.where(torch.arange(w) < 6, 2.0, 20.0).repeat(h, 1)
    flow = torch.zeros(h, w, 2)
    flow[:, :6, 0] = 2.0
    splat = forward_splat(image, flow, depth, 1.0)
    assert torch.allclose(splat.image[:, 6:8, 0], torch.ones(h, 2))


@pytest.mark.parametrize("shift, bar_wins", [(0.3, False), (0.7, True)])
def test_a_silhouette_sliver_does_not_hide_the_background(shift, bar_wins):
    """A near bar moved by a fraction of a pixel over a far background: the pixel beside its edge shows
    the bar only once the bar covers its centre. A plain z-buffer let the 0.3-weight sliver win there
    (each foreground object dilated by a pixel, flickering events along every moving silhouette)."""
    h, w = 4, 12
    image = torch.zeros(h, w, 1)
    image[:, :6] = 1.0  # the bar, columns 0..5, at depth 2; the background at depth 20 stays put
    depth = torch.where(torch.arange(w) < 6, 2.0, 20.0).repeat(h, 1)
    flow = torch.zeros(h, w, 2)
    flow[:, :6, 0] = shift
    splat = forward_splat(image, flow, depth, 1.0)
    beside = splat.image[:, 6, 0]
    assert splat.covered[:, 6].all()
    assert torch.allclose(beside, torch.full((h,), float(bar_wins)))
    assert torch.allclose(splat.depth[:, 6], torch.full((h,), 2.0 if bar_wins else 20.0))


def test_a_surface_coming_closer_is_cross_faded_not_taken_from_one_keyframe():
    """A wall 2 % nearer in the second keyframe (more than the 1 % z-buffer slack) and brighter: at each t
    the two keyframes see the same surface, so the output is their time cross-fade. Compared at their
    keyframes' depths, the second one looked nearer and won alone: a jump at the first sub-frame."""
    from eventkubric.upsample.interpolators import FramePair

    h, w = 8, 8
    ones = np.ones((h, w, 3), np.float32)
    zero_flow = np.zeros((h, w, 2), np.float32)
    pair = FramePair(ones, 2 * ones, zero_flow, zero_flow, np.full((h, w), 10.0, np.float32),
                     np.full((h, w), 9.8, np.float32))
    out = make_interpolator("exact", UpsampleConfig())(pair, [0.125, 0.875])
    assert np.allclose(out[0], 1.125, atol=1e-5) and np.allclose(out[1], 1.875, atol=1e-5)


@pytest.mark.parametrize("shift", [0.3, 1.5])
def test_sub_pixel_motion_takes_the_cross_fade(shift):
    """A stripe pattern moving `shift` px per interval: the frame at t = ½ is the keyframes' cross-fade
    below ½ px of motion, and the warp from 1 px."""
    from eventkubric.upsample.interpolators import FramePair

    def texture(x, y):
        return np.repeat((0.5 + 0.4 * np.sin(2 * np.pi * x / 6.0))[..., None], 3, -1).astype(np.float32)

    h, w = 16, 24
    y, x = np.mgrid[0:h, 0:w].astype(np.float32)
    flow = np.zeros((h, w, 2), np.float32)
    flow[..., 0] = shift
    depth = np.full((h, w), 10.0, np.float32)
    pair = FramePair(texture(x, y), texture(x - shift, y), flow, -flow, depth, depth)
    out = make_interpolator("exact", UpsampleConfig())(pair, [0.5])[0]
    crossfade = 0.5 * (pair.radiance0 + pair.radiance1)
    warped = texture(x - 0.5 * shift, y)
    inner = (slice(2, -2), slice(3, -3))
    if shift < 0.5:
        assert np.allclose(out, crossfade, atol=1e-6)
    else:
        assert np.abs(out - warped)[inner].max() < 0.25 * np.abs(crossfade - warped)[inner].max()


def test_a_silhouette_pixel_the_other_keyframe_contradicts_does_not_win_at_the_keyframe():
    """A near bar moves 3 px per interval over a background moving 1 px. The second keyframe's pixel
    behind the bar's trailing edge is a mixed pixel: the bar's depth and flow, half its colour. Moved back
    to t = 0 it lands where the first keyframe sees background, and won the z-test there alone: the
    stream jumped at the keyframe itself (0.2 -> 0.6). The first keyframe contradicts it, so the stream
    starts at the first keyframe everywhere."""
    from eventkubric.upsample.interpolators import FramePair

    h, w, bar, background = 4, 16, 1.0, 0.2
    column = np.arange(w)

    def frame(bar_columns, values_at=None):
        image = np.where(np.isin(column, bar_columns), bar, background).astype(np.float32)
        depth = np.where(np.isin(column, bar_columns), 2.0, 20.0).astype(np.float32)
        motion = np.where(np.isin(column, bar_columns), 3.0, 1.0).astype(np.float32)
        for col, value in (values_at or {}).items():  # the mixed pixel: the bar's depth and motion
            image[col], depth[col], motion[col] = value, 2.0, 3.0
        flow = np.zeros((h, w, 2), np.float32)
        flow[..., 0] = motion
        return np.repeat(np.tile(image, (h, 1))[..., None], 3, -1), flow, np.tile(depth, (h, 1))

    image0, flow0, depth0 = frame([2, 3, 4, 5])
    image1, flow1, depth1 = frame([5, 6, 7, 8], values_at={4: 0.6})
    pair = FramePair(image0, image1, flow0, -flow1, depth0, depth1)
    start = make_interpolator("exact", UpsampleConfig())(pair, [1e-3])[0]
    assert np.allclose(start, image0, atol=0.01)
