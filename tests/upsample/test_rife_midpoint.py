"""RIFE's midpoint mode treats both frames alike: the answer must not depend on which one comes first."""

import numpy as np
import pytest
from scipy.ndimage import gaussian_filter
from scipy.ndimage import shift as nd_shift

from eventkubric.bench.gpu.sliding_square import sliding_square
from eventkubric.config.settings import UpsampleConfig
from eventkubric.upsample.interpolators import FramePair, RifeInterpolator

TIMES = [0.125, 0.25, 0.5, 0.625, 0.875]


@pytest.fixture(scope="module")
def occluding_pair() -> FramePair:
    """A textured square sliding over a panning background: occlusion and disocclusion on every side."""
    frames = sliding_square(96, 96, 2, background_velocity=(3.0, 1.0), square_velocity=(-6.0, 4.0),
                            square_size=40)
    return FramePair(frames["radiance"][0], frames["radiance"][1])


def test_swapping_the_frames_and_reversing_time_gives_the_same_frames(rife_net, occluding_pair):
    rife = RifeInterpolator(UpsampleConfig(device="cpu"), net=rife_net)
    forward = rife(occluding_pair, TIMES)
    swapped = rife(FramePair(occluding_pair.radiance1, occluding_pair.radiance0), [1 - t for t in TIMES])
    log_error = np.abs(np.log(forward + 1e-3) - np.log(swapped + 1e-3))
    assert log_error.max() < 1e-3


def test_time_blend_cross_fades_by_time_alone(rife_net):
    """With rife_blend = "time" a flat pair (warping cannot change it) becomes exactly (1 - t) A + t B, so
    the change between the two frames is spread evenly over the interval, whatever the network's mask."""
    flat0, flat1 = np.full((32, 32, 3), 0.2, np.float32), np.full((32, 32, 3), 0.4, np.float32)
    pair = FramePair(flat0, flat1)
    frames = RifeInterpolator(UpsampleConfig(device="cpu", rife_blend="time"), net=rife_net)(pair, TIMES)
    expected = np.array([0.2 + 0.2 * t for t in TIMES], np.float32)[:, None, None, None]
    assert np.abs(frames - expected).max() < 1e-6
    by_mask = RifeInterpolator(UpsampleConfig(device="cpu"), net=rife_net)(pair, TIMES)
    assert by_mask.min() >= 0.2 - 1e-6 and by_mask.max() <= 0.4 + 1e-6  # a convex combination either way


@pytest.mark.parametrize("t", [0.25, 0.5])
def test_frames_inside_the_interval_keep_the_texture_sharp(rife_net, t):
    """A smooth random texture translated by (4.5, 2.5) px: the frame at t must be the texture moved by t
    times that, with its contrast. Sampled bilinearly, as before, the frames lost contrast inside the
    interval (std 0.946 of the truth's at t = 0.25, log error 0.025) and their events came late."""
    size, shift = 96, np.array([4.5, 2.5])
    base = gaussian_filter(np.random.default_rng(0).random((2 * size, 2 * size)), 1.2)
    base = 0.5 + 0.15 * (base - base.mean()) / base.std()

    def texture(offset):
        moved = nd_shift(base, offset[::-1], order=5, mode="wrap")[size // 2:size // 2 + size,
                                                                    size // 2:size // 2 + size]
        return np.repeat(np.clip(moved, 0.05, None)[..., None], 3, -1).astype(np.float32)

    pair = FramePair(texture(np.zeros(2)), texture(shift))
    frame = RifeInterpolator(UpsampleConfig(device="cpu"), net=rife_net)(pair, [t])[0]
    truth = texture(t * shift)
    inner = (slice(10, -10), slice(10, -10))  # away from the borders, which the texture enters and leaves
    assert np.abs(np.log(frame) - np.log(truth))[inner].mean() < 0.012
    assert frame[inner].std() > 0.98 * truth[inner].std()
