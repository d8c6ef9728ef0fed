"""The network with the real weights against exactly known intermediate frames of a translated texture."""

import numpy as np
import pytest
import torch

from eventkubric.errors import InputError

H, W = 72, 88  # not multiples of 32: padding and cropping are exercised
MARGIN = 12  # border pixels whose content enters the view during the motion


def shifted(texture, dx: float, dy: float) -> torch.Tensor:
    """The texture translated by (dx, dy) px, as a [1,3,H,W] tensor."""
    ys, xs = np.mgrid[0:H, 0:W].astype(np.float64)
    return torch.from_numpy(texture(xs - dx, ys - dy)).permute(2, 0, 1)[None]


def psnr(a: torch.Tensor, b: torch.Tensor) -> float:
    inner = (..., slice(MARGIN, -MARGIN), slice(MARGIN, -MARGIN))
    return float(-10 * torch.log10(((a[inner] - b[inner]) ** 2).mean()))


MOTION = (8.0, -4.0)  # px over the interval


@pytest.mark.parametrize("t", [0.5, 0.25])
def test_translation_is_interpolated_close_to_truth_and_beats_linear(rife_net, texture, t):
    img0, img1 = shifted(texture, 0, 0), shifted(texture, *MOTION)
    truth = shifted(texture, t * MOTION[0], t * MOTION[1])
    with torch.no_grad():
        out = rife_net(img0, img1, t)
        est = rife_net.estimate(img0, img1, t)
    assert out.shape == img0.shape
    assert psnr(out, truth) > 36.0
    assert psnr(out, truth) > psnr((1 - t) * img0 + t * img1, truth) + 10.0
    inner = est.flow[0, :, MARGIN:-MARGIN, MARGIN:-MARGIN].median(-1).values.median(-1).values
    expected = torch.tensor([-t * MOTION[0], -t * MOTION[1], (1 - t) * MOTION[0], (1 - t) * MOTION[1]])
    assert torch.allclose(inner, expected, atol=0.35), inner


def test_batched_timesteps_match_single_calls(rife_net, texture):
    img0, img1 = shifted(texture, 0, 0), shifted(texture, *MOTION)
    ts = torch.tensor([0.2, 0.5, 0.9])
    with torch.no_grad():
        batch = rife_net(img0.expand(3, -1, -1, -1), img1.expand(3, -1, -1, -1), ts)
        singles = torch.cat([rife_net(img0, img1, float(t)) for t in ts])
    assert torch.allclose(batch, singles, atol=1e-4)


def test_bad_inputs_are_rejected(rife_net):
    img = torch.zeros(1, 3, 32, 32)
    with pytest.raises(InputError, match="equal shape"):
        rife_net(img, torch.zeros(1, 3, 32, 40), 0.5)
    with pytest.raises(InputError, match=r"\[B,3,H,W\]"):
        rife_net(torch.zeros(1, 1, 32, 32), torch.zeros(1, 1, 32, 32), 0.5)
    with pytest.raises(InputError, match=r"\[0, 1\]"):
        rife_net(img, img, 1.5)
    with pytest.raises(InputError, match="one per image"):
        rife_net(img.expand(2, -1, -1, -1), img.expand(2, -1, -1, -1), torch.tensor([0.1, 0.2, 0.3]))
