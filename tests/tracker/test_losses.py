"""Losses on hand-built values: L_tp iteration weights and masks, L_vis, L_fa and the twin mapping."""

import math

import pytest
import torch

from eventkubric.tracker.losses import (feature_alignment_loss, mirror_steps, track_loss, twin_descriptors,
                                        visibility_loss)
from eventkubric.tracker.model import TrackerOutput, WindowOutput
from eventkubric.tracker.synthetic import rotate_points


def _output(estimates, logits, active):
    window = WindowOutput(0, estimates, logits, active, torch.zeros(1))
    return TrackerOutput(estimates[-1], logits, [window], torch.zeros(1))


def test_track_loss_weights_iterations_and_skips_undefined_entries():
    t, n = 3, 2
    gt = torch.zeros(1, t, n, 2)
    queries = torch.tensor([[[0.0, 0, 0], [1.0, 0, 0]]])
    visibility = torch.ones(1, t, n)
    visibility[0, 2, 0] = 0  # occluded: ignored
    first = torch.zeros(1, t, n, 2)
    first[..., 0] = 2.0  # L1 mean over (x, y) = 1
    second = torch.zeros(1, t, n, 2)
    second[..., 0] = 1.0  # 0.5
    for est in (first, second):
        est[0, 2, 0] = 1e3  # occluded entry
        est[0, 0, 1] = 1e3  # before point 1's query
    out = _output([first, second], torch.zeros(1, t, n), torch.ones(1, n, dtype=torch.bool))
    assert track_loss(out, gt, visibility, queries, gamma=0.8).item() == pytest.approx(0.8 * 1.0 + 0.5)


def test_visibility_loss_is_bce_on_logits():
    out = _output([torch.zeros(1, 2, 1, 2)], torch.tensor([[[0.0], [2.0]]]), torch.ones(1, 1, dtype=torch.bool))
    vis = torch.tensor([[[1.0], [0.0]]])
    expected = (math.log(2) + math.log(1 + math.exp(2))) / 2
    assert visibility_loss(out, vis, torch.zeros(1, 1, 3)).item() == pytest.approx(expected, rel=1e-5)


def test_feature_alignment_is_zero_for_identical_and_one_for_orthogonal_descriptors():
    d = torch.randn(2, 4, 5, 8)
    assert feature_alignment_loss(d, d.clone()).item() == pytest.approx(0.0, abs=1e-6)
    assert feature_alignment_loss(d, 3.0 * d).item() == pytest.approx(0.0, abs=1e-6)  # scale-free
    a = torch.zeros(2, 4, 5, 8)
    b = torch.zeros(2, 4, 5, 8)
    a[..., 0], b[..., 1] = 1.0, 2.0
    assert feature_alignment_loss(a, b).item() == pytest.approx(1.0)
    assert feature_alignment_loss(a, -a).item() == pytest.approx(4.0)
    mask = torch.zeros(2, 4, 5, dtype=torch.bool)
    mask[0, 0, 0] = True
    mixed = b.clone()
    mixed[0, 0, 0] = a[0, 0, 0]
    assert feature_alignment_loss(a, mixed, mask).item() == pytest.approx(0.0)


@pytest.mark.parametrize("k", [1, 2, 3])
def test_twin_mapping_pairs_each_step_with_its_mirror(k):
    """Features of a time-inverted, rotated copy sampled at the twin's tracks match the original's at the
    mirrored step: L_fa = 0 with the mapping, clearly not without it."""
    g = torch.Generator().manual_seed(k)
    t, n, size = 6, 7, 32
    fmaps = torch.randn(1, t, 8, size // 4, size // 4, generator=g)
    tracks = torch.rand(1, t, n, 2, generator=g) * (size - 1)
    twin_fmaps = torch.rot90(fmaps.flip(1), k, dims=(-2, -1))
    twin_tracks = torch.from_numpy(rotate_points(tracks.flip(1).numpy(), k, size, size)).float()
    d, d_twin = twin_descriptors(fmaps, tracks, twin_fmaps, twin_tracks)
    assert feature_alignment_loss(d, d_twin).item() < 1e-6
    time_index = torch.arange(t - 1, -1, -1)[None]  # the loader's twin_time_index
    d, d_twin = twin_descriptors(fmaps, tracks, twin_fmaps, twin_tracks, time_index)
    assert feature_alignment_loss(d, d_twin).item() < 1e-6
    wrong = twin_descriptors(fmaps, tracks, twin_fmaps, twin_tracks, torch.arange(t)[None])
    assert feature_alignment_loss(*wrong).item() > 0.1


def test_twin_mapping_follows_a_non_trivial_time_index():
    """A twin whose steps are a shuffled order of the sample's steps is paired through time_index."""
    g = torch.Generator().manual_seed(5)
    t, n = 5, 4
    fmaps = torch.randn(1, t, 8, 8, 8, generator=g)
    tracks = torch.rand(1, t, n, 2, generator=g) * 31
    order = torch.tensor([[2, 0, 4, 1, 3]])  # twin step j shows sample step order[j]
    d, d_twin = twin_descriptors(fmaps, tracks, fmaps[:, order[0]], tracks[:, order[0]], order)
    assert feature_alignment_loss(d, d_twin).item() < 1e-6
    assert feature_alignment_loss(*twin_descriptors(fmaps, tracks, fmaps[:, order[0]],
                                                    tracks[:, order[0]])).item() > 0.1


def test_mirror_steps_follows_an_explicit_index():
    x = torch.arange(2 * 4).reshape(2, 4).float()[..., None]
    index = torch.tensor([[3, 2, 1, 0], [1, 0, 3, 2]])
    assert mirror_steps(x, index)[..., 0].tolist() == [[3, 2, 1, 0], [5, 4, 7, 6]]
    assert torch.equal(mirror_steps(x), x.flip(1))


def test_padded_tracks_are_left_out_of_the_losses():
    t, n = 2, 2
    gt = torch.zeros(1, t, n, 2)
    est = torch.zeros(1, t, n, 2)
    est[0, :, 1] = 100.0  # padded track: far off and "occluded" but masked away
    vis = torch.ones(1, t, n)
    vis[0, :, 1] = 0
    logits = torch.full((1, t, n), 20.0)
    out = _output([est], logits, torch.ones(1, n, dtype=torch.bool))
    mask = torch.tensor([[1.0, 0.0]])
    queries = torch.zeros(1, n, 3)
    assert track_loss(out, gt, vis, queries, track_mask=mask).item() == 0.0
    assert visibility_loss(out, vis, queries, track_mask=mask).item() < 1e-6
    assert visibility_loss(out, vis, queries).item() > 1.0
