"""The keyframe resampler of `exact` against analytic images whose values between the pixels are known."""

import math

import numpy as np
import pytest
import torch
import torch.nn.functional as F

from eventkubric.config.settings import UpsampleConfig
from eventkubric.upsample.interpolators import FramePair
from eventkubric.upsample.lanczos import OversampledFrames, oversample, pixel_grid, sample_sharp
from eventkubric.upsample.registry import make_interpolator

SIZE = 48


def _texture(x: torch.Tensor, y: torch.Tensor) -> torch.Tensor:
    """A positive radiance of two oblique sinusoids at 0.18 and 0.33 cycles per pixel (Nyquist is 0.5):
    the kind of fine texture a 64-pixel bench render carries."""
    return 1.0 + 0.4 * torch.cos(2 * math.pi * (0.18 * x + 0.05 * y)) \
        + 0.3 * torch.cos(2 * math.pi * (0.07 * x - 0.33 * y) + 1.0)


def _pixels(shift: tuple[float, float] = (0.0, 0.0)) -> torch.Tensor:
    ys, xs = torch.meshgrid(torch.arange(SIZE, dtype=torch.float64), torch.arange(SIZE, dtype=torch.float64),
                            indexing="ij")
    return _texture(xs + shift[0], ys + shift[1])[..., None]


def _plain_bicubic(image: torch.Tensor, offset: torch.Tensor) -> torch.Tensor:
    """What `exact` sampled with before: torch's bicubic straight from the pixels, clamped to the range of
    the four nearest."""
    x = torch.arange(SIZE, dtype=image.dtype).view(1, SIZE) + offset[..., 0]
    y = torch.arange(SIZE, dtype=image.dtype).view(SIZE, 1) + offset[..., 1]
    cubic = F.grid_sample(image.permute(2, 0, 1)[None], pixel_grid(x, y, SIZE, SIZE), mode="bicubic",
                          padding_mode="border", align_corners=True)[0].permute(1, 2, 0)
    x0, y0 = x.floor().long(), y.floor().long()
    corners = torch.stack([image[(y0 + dy).clamp(0, SIZE - 1), (x0 + dx).clamp(0, SIZE - 1)]
                           for dx in (0, 1) for dy in (0, 1)])
    return torch.minimum(torch.maximum(cubic, corners.amin(0)), corners.amax(0))


def _sampled(image: torch.Tensor, offset: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """`sample_sharp` of `image` at p + offset on one flat surface."""
    depth = torch.ones(SIZE, SIZE, dtype=image.dtype)
    return sample_sharp(image, oversample(image.permute(2, 0, 1)[None]), offset, depth, depth,
                        torch.full_like(depth, 0.01))


def test_oversampling_keeps_every_pixel_exactly():
    image = _pixels()
    fine = oversample(image.permute(2, 0, 1)[None])
    assert fine.shape == (1, 1, 2 * SIZE - 1, 2 * SIZE - 1)
    assert torch.equal(fine[0, :, ::2, ::2], image.permute(2, 0, 1))


@pytest.mark.parametrize("shift", [(0.5, 0.5), (0.25, -0.4), (1.3, 0.7)])
def test_samples_between_pixels_are_closer_to_the_texture_than_bicubic(shift):
    """Sampled at p + shift, the result must equal the texture there; the plain bicubic blurs fine texture
    most half-way between pixels, the contrast dip the event simulator turned into early events."""
    image, truth = _pixels(), _pixels(shift)
    offset = torch.tensor(shift, dtype=image.dtype).expand(SIZE, SIZE, 2)
    ours, clean = _sampled(image, offset)
    inner = (slice(6, -6), slice(6, -6))  # away from the repeated border
    error = (ours - truth)[inner].abs().mean()
    bicubic_error = (_plain_bicubic(image, offset) - truth)[inner].abs().mean()
    assert clean.all()
    assert error < 0.6 * bicubic_error
    assert error < 0.025


def test_whole_pixel_shifts_return_the_pixels():
    image = _pixels()
    offset = torch.tensor((2.0, -1.0), dtype=image.dtype).expand(SIZE, SIZE, 2)
    ours, _ = _sampled(image, offset)
    assert torch.allclose(ours[2:-2, 2:-3], image[1:-3, 4:-1], atol=1e-12)


def test_a_keyframe_is_oversampled_once_while_it_is_held():
    """Each keyframe bounds two intervals, and an interval's sub-frames come in several batches: one
    oversampling serves them all, and a third keyframe lets the oldest go."""
    frames = OversampledFrames()
    arrays = [np.random.default_rng(i).random((8, 8, 3), dtype=np.float32) for i in range(3)]
    tensors = [torch.from_numpy(a).permute(2, 0, 1)[None] for a in arrays]
    first = frames(arrays[0], tensors[0])
    assert frames(arrays[0], tensors[0]) is first
    assert torch.equal(first, oversample(tensors[0]))
    frames(arrays[1], tensors[1])
    assert frames(arrays[0], tensors[0]) is first  # the last two are held
    frames(arrays[2], tensors[2])
    assert frames(arrays[0], tensors[0]) is not first


def test_exact_frames_do_not_depend_on_how_they_are_batched():
    image = _pixels().float().expand(SIZE, SIZE, 3).contiguous().numpy()
    flow = np.zeros((SIZE, SIZE, 2), np.float32)
    flow[..., 0], flow[..., 1] = 2.6, -1.3
    depth = np.full((SIZE, SIZE), 4.0, np.float32)
    pair = FramePair(image, np.roll(image, (-1, 3), axis=(0, 1)), flow, -flow, depth, depth)
    times = [0.2, 0.4, 0.6, 0.8]
    whole = make_interpolator("exact", UpsampleConfig())(pair, times)
    interpolator = make_interpolator("exact", UpsampleConfig())
    batched = np.concatenate([interpolator(pair, times[:1]), interpolator(pair, times[1:])])
    assert np.array_equal(whole, batched)
