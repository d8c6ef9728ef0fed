"""The exact-ETAP variant: the state-dict layout of ETAP's published checkpoints, and ETAP's outputs on
the same inputs and weights (fixture made once with ETAP's code, see fixtures/etap_model/PROVENANCE.md)."""

import json
from pathlib import Path

import numpy as np
import pytest
import torch

from eventkubric.tracker.etap_model import EtapModel
from tests.tracker.etap_weights import seeded_weights

FIXTURE = Path(__file__).parent / "fixtures" / "etap_model"


def test_state_dict_has_the_keys_and_shapes_of_etaps_checkpoints():
    model = EtapModel(in_channels=10, model_resolution=(512, 512))
    expected = json.loads((FIXTURE / "etap_state_dict_shapes.json").read_text())
    assert {k: list(v.shape) for k, v in model.state_dict().items()} == expected
    assert sum(p.numel() for p in model.parameters()) == 45_480_739


@pytest.fixture(scope="module")
def reference():
    return np.load(FIXTURE / "etap_forward.npz")


@pytest.fixture(scope="module")
def seeded_model():
    torch.set_num_threads(1)
    model = EtapModel(in_channels=10, model_resolution=(32, 32))
    model.load_state_dict(seeded_weights(model))
    return model.eval()


def test_forward_equals_etaps_on_the_same_inputs_and_weights(seeded_model, reference):
    assert np.abs(seeded_model.time_emb.numpy() - reference["time_emb"]).max() <= 1e-6
    assert np.abs(seeded_model.pos_emb.numpy() - reference["pos_emb"]).max() <= 1e-6
    video, queries = torch.from_numpy(reference["video"]), torch.from_numpy(reference["queries"])
    with torch.no_grad():
        out = seeded_model(video, queries, iters=3)
        train = seeded_model(video, queries, iters=2, is_train=True)
    # Tolerances sit above the model's own float32 rounding sensitivity: jittering the input by 1e-7
    # (relative) moves its outputs by up to 7e-4 px / 5e-4 in visibility (measured), so the bits differ by
    # CPU kind (the fixture, made on another machine, is 5.8e-4 px / 3.5e-4 away on an AMD EPYC). Any rule
    # that differs from ETAP's moves them by far more than these bounds.
    assert np.abs(out.tracks.numpy() - reference["coords"]).max() <= 3e-3  # pixels, values up to ~40
    assert np.abs(out.visibility.numpy() - reference["vis"]).max() <= 2e-3
    window_tracks = np.stack([np.stack([p.numpy() for p in w]) for w in train.window_tracks])
    assert np.abs(window_tracks - reference["train_coords"]).max() <= 3e-3
    window_vis = np.stack([v.numpy() for v in train.window_visibility])
    assert np.abs(window_vis - reference["train_vis"]).max() <= 2e-3
    assert np.array_equal(train.query_mask.numpy(), reference["train_mask"])


def test_padded_tracks_take_no_part_in_point_attention():
    """The loader's track_mask (not in ETAP): moving a padded track changes no real track's output."""
    torch.manual_seed(0)
    model = EtapModel(in_channels=2, num_virtual_tracks=4, model_resolution=(32, 32)).eval()
    video = torch.randn(1, 8, 2, 32, 32)
    queries = torch.tensor([[[0, 4.0, 5.0], [0, 9.0, 3.0], [0, 2.0, 2.0]]])
    moved = queries.clone()
    moved[0, 2, 1:] = torch.tensor([25.0, 20.0])
    mask = torch.tensor([[1.0, 1.0, 0.0]])
    with torch.no_grad():
        a, b = (model(video, q, iters=1, track_mask=mask).tracks[..., :2, :] for q in (queries, moved))
        c = model(video, moved, iters=1).tracks[..., :2, :]
    assert torch.equal(a, b) and not torch.allclose(a, c)
