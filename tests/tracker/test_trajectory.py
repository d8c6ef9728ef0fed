"""Smooth paths (tracker/trajectory.fit_paths): exact on polynomial motion, held to the query point,
blind to the clip's padding, and they average noise away."""

from __future__ import annotations

import torch

from eventkubric.tracker.trajectory import fit_paths

STEPS, TRACKS = 8, 3


def parabolas(start: int = 0) -> torch.Tensor:
    """[1, STEPS, TRACKS, 2] positions on a different parabola per track."""
    t = torch.arange(start, start + STEPS, dtype=torch.float64)[:, None]
    a = torch.tensor([0.7, -0.4, 1.3], dtype=torch.float64)
    c = torch.tensor([0.05, 0.02, -0.08], dtype=torch.float64)
    x = 10 + a * t + c * t ** 2
    y = 20 - 0.5 * a * t
    return torch.stack([x, y], dim=-1)[None]


def test_a_path_of_the_fit_degree_is_kept_exactly():
    paths = parabolas()
    q_t = torch.tensor([[0, 2, 5]])
    q_xy = paths[0, q_t[0], torch.arange(TRACKS)][None]
    fitted = fit_paths(paths, q_t, q_xy, 0, STEPS - 1, 2)
    after = torch.arange(STEPS)[:, None] >= q_t[0]
    assert torch.allclose(fitted[0][after], paths[0][after], atol=1e-4)


def test_an_anchored_path_passes_through_its_query_point_and_leaves_earlier_steps():
    paths = parabolas()
    noisy = paths + 0.3 * torch.randn(paths.shape, generator=torch.Generator().manual_seed(0), dtype=paths.dtype)
    q_t = torch.tensor([[0, 3, 5]])
    q_xy = paths[0, q_t[0], torch.arange(TRACKS)][None]
    fitted = fit_paths(noisy, q_t, q_xy, 0, STEPS - 1, 2)
    for n, q in enumerate(q_t[0].tolist()):
        assert torch.allclose(fitted[0, q, n], q_xy[0, n], atol=1e-5)  # the query point itself
        assert torch.equal(fitted[0, :q, n], noisy[0, :q, n])  # before its query: untouched


def test_the_fit_averages_noise_and_a_line_cannot_follow_a_parabola():
    paths = parabolas()
    gen = torch.Generator().manual_seed(1)
    noisy = paths + 0.5 * torch.randn(paths.shape, generator=gen, dtype=paths.dtype)
    q_t = torch.zeros(1, TRACKS, dtype=torch.long)
    q_xy = paths[:, 0]
    error = lambda estimate: (estimate - paths)[0, 1:].norm(dim=-1).mean()  # noqa: E731
    assert error(fit_paths(noisy, q_t, q_xy, 0, STEPS - 1, 2)) < 0.6 * error(noisy)
    assert error(fit_paths(paths, q_t, q_xy, 0, STEPS - 1, 1)) > 0.05  # degree 1 bends the parabolas


def test_a_window_after_the_query_fits_freely_and_ignores_padding():
    paths = parabolas(start=4)
    padded = paths.clone()
    padded[:, 6:] = 1e3  # steps past the clip's last step: repeated frames, garbage estimates
    q_t = torch.zeros(1, TRACKS, dtype=torch.long)  # queried in an earlier window
    fitted = fit_paths(padded, q_t, torch.zeros(1, TRACKS, 2, dtype=paths.dtype), 4, 9, 2)
    assert torch.allclose(fitted[0, :6], paths[0, :6], atol=1e-4)
    assert torch.equal(fitted[0, 6:], padded[0, 6:])
