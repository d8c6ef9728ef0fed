"""Padded tracks do not change real ones. On a generated sample with fewer visible tracks than the item
size, the loader pads the item; the predictions (evaluation) and the losses (training) of both models on
the real tracks must equal those on the same item without the padding, which is what ETAP's own loader
returns (it keeps only the real tracks)."""

import pytest
import torch
from torch.utils.data import default_collate

from eventkubric.loader import EventKubricDataset
from eventkubric.tracker.etap_model import EtapModel, etap_predictions
from eventkubric.tracker.evaluate import tracker_predictions
from eventkubric.tracker.objective import TrainingObjective
from eventkubric.tracker.variants import build_tracker
from tests.tracker.etap_weights import conditioned_weights

ITEM_TRACKS = 100  # the smoke preset keeps 64 tracks per sample, so at least 36 of these are padding


@pytest.fixture(scope="module")
def padded_batch(generated_root):
    data = EventKubricDataset(generated_root, "train", num_steps=5, num_events=20_000, traj_per_sample=ITEM_TRACKS)
    batch = default_collate([data[0]])
    real = int(batch["track_mask"].sum())
    assert 0 < real < ITEM_TRACKS  # the item really is padded
    return batch


def real_only(batch: dict) -> dict:
    """The item as ETAP's loader gives it: only the real tracks, no mask."""
    keep = batch["track_mask"][0] > 0.5
    out = {key: value for key, value in batch.items() if key != "track_mask"}
    out["queries"] = batch["queries"][:, keep]
    for key in ("tracks", "visibility"):
        out[key] = batch[key][:, :, keep]
    return out


def etap_model(virtual_tracks: int = 8) -> EtapModel:
    model = EtapModel(in_channels=10, num_virtual_tracks=virtual_tracks, model_resolution=(64, 64))
    model.load_state_dict(conditioned_weights(model))
    return model.eval()


# as many virtual tracks as item tracks: ETAP's length rule would mask the wrong axis there
@pytest.mark.parametrize("virtual_tracks", [8, ITEM_TRACKS])
def test_etap_evaluation_of_real_tracks_ignores_the_padding(padded_batch, virtual_tracks):
    model = etap_model(virtual_tracks)
    keep = padded_batch["track_mask"][0] > 0.5
    with torch.no_grad():
        tracks, visible = etap_predictions(model, padded_batch)
        alone_tracks, alone_visible = etap_predictions(model, real_only(padded_batch))
        unmasked = model(padded_batch["representations"], padded_batch["queries"], iters=6).tracks
    # measured on a smoke sample: 0.0 px with the mask, 0.12 px without it (64 real + 36 padded tracks)
    assert (tracks[:, :, keep] - alone_tracks).abs().max() <= 1e-4
    assert torch.equal(visible[:, :, keep], alone_visible)
    assert (unmasked[:, :, keep] - alone_tracks).abs().max() > 1e-2


def test_etap_style_evaluation_of_real_tracks_ignores_the_padding(padded_batch, tiny_config):
    torch.manual_seed(0)
    model = build_tracker(tiny_config.model).eval()
    keep = padded_batch["track_mask"][0] > 0.5
    with torch.no_grad():
        tracks, visible = tracker_predictions(model, padded_batch)
        alone_tracks, alone_visible = tracker_predictions(model, real_only(padded_batch))
    assert (tracks[:, :, keep] - alone_tracks).abs().max() <= 1e-4
    assert torch.equal(visible[:, :, keep], alone_visible)


@pytest.mark.parametrize("variant", ["etap_style", "etap"])
def test_training_losses_ignore_the_padding(padded_batch, tiny_config, variant):
    cfg = tiny_config.model
    if variant == "etap":
        cfg.variant, cfg.num_virtual_tracks, cfg.train_iterations = "etap", 8, 2
    torch.manual_seed(0)
    tracker = build_tracker(cfg)
    if variant == "etap":
        tracker.load_state_dict(conditioned_weights(tracker))
    objective = TrainingObjective(tracker, tiny_config.loss).train()
    with torch.no_grad():
        padded = objective(padded_batch, align=False)
        alone = objective(real_only(padded_batch), align=False)
    for key in ("track", "visibility"):
        assert padded[key].item() == pytest.approx(alone[key].item(), rel=1e-5), key
