"""The synthetic moving-blobs and rigid-texture items: tracks follow the content, twins are exact time inversions."""

import numpy as np
import pytest
import torch

from eventkubric.tracker.feature_sampling import sample_features
from eventkubric.tracker.synthetic import MovingBlobsDataset, RigidTextureDataset, rotate_points

KINDS = [MovingBlobsDataset, RigidTextureDataset]


def test_items_follow_the_loader_contract():
    item = MovingBlobsDataset(num_steps=9, num_tracks=12, height=24, width=40)[0]
    assert item["representations"].shape == (9, 10, 24, 40)
    assert item["tracks"].shape == (9, 12, 2) and item["visibility"].shape == (9, 12)
    assert item["queries"].shape == (12, 3) and torch.equal(item["track_mask"], torch.ones(12))
    assert all(v.dtype == torch.float32 for v in item.values())
    q_t = item["queries"][:, 0].long()
    n = torch.arange(12)
    assert torch.all(item["visibility"][q_t, n] == 1)  # queried where visible
    assert torch.allclose(item["queries"][:, 1:], item["tracks"][q_t, n])


@pytest.mark.parametrize("kind", KINDS)
def test_visible_track_points_keep_their_brightness(kind):
    """Brightness constancy: the texture under a visible track point is the same at every step."""
    ds = kind(num_steps=10, num_tracks=40, seed=3)
    scene, tracks, visible, _ = ds.scene(0)
    values = np.stack([scene.intensity(tracks[t], float(t)) for t in range(10)])
    for n in range(40):
        v = values[visible[:, n], n]
        assert np.ptp(v) < 1e-9, n
    # the points do move, so constancy is not trivially true
    assert np.abs(tracks[-1] - tracks[0]).max() > 5.0


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("k", [0, 1, 3])
def test_twin_is_the_rotated_time_inversion(k, kind):
    ds = kind(num_steps=7, num_tracks=10, height=32, width=24, twins=True, twin_rotation=k)
    item = ds[0]
    rep, twin_rep = item["representations"], item["twin_representations"]
    last = 6
    # channel 0 holds the change over one step: running time backwards negates the next step's change
    for t in range(last):
        expected = -torch.rot90(rep[t + 1, 0], k, dims=(-2, -1))
        assert torch.allclose(twin_rep[last - t, 0], expected, atol=1e-5)
    # rotated tracks land where the rotated images have the same content
    rotated = torch.rot90(rep, k, dims=(-2, -1))
    here = sample_features(rep[None], item["tracks"][None], cell=1)
    there = sample_features(rotated[None], item["twin_tracks"].flip(0)[None], cell=1)
    assert torch.allclose(here, there, atol=1e-4)
    assert torch.equal(item["twin_visibility"], item["visibility"].flip(0))
    assert item["twin_time_index"].tolist() == list(range(last, -1, -1))
    assert int(item["twin_rotation"]) == k


def test_rotate_points_four_quarter_turns_is_identity():
    xy = np.random.default_rng(0).uniform(0, 30, (5, 2))
    assert np.allclose(rotate_points(xy, 4, 31, 17), xy)
    assert np.allclose(rotate_points(rotate_points(xy, 1, 31, 17), 3, 17, 31), xy)


def test_rigid_textures_move_rigidly_from_sub_pixel_to_several_pixel_steps():
    """Every point of a clip keeps its distances to the others (rotation plus translation), and over the
    clips the per-step motion spans sub-pixel to several pixels, with rotations among them."""
    ds = RigidTextureDataset(num_samples=64, num_steps=8, num_tracks=12, height=48, width=48, seed=0)
    speeds, spins = [], []
    for i in range(len(ds)):
        scene, tracks, _, _ = ds.scene(i)
        gaps = np.linalg.norm(tracks[:, :, None] - tracks[:, None], axis=-1)
        assert np.allclose(gaps, gaps[0], atol=1e-9)
        speeds.append(np.linalg.norm(np.diff(tracks, axis=0), axis=-1).mean())
        spins.append(abs(np.rad2deg(scene.spin)))
    assert min(speeds) < 1.0 and max(speeds) > 2.5
    assert max(spins) > 2.0 and min(spins) < 0.5
