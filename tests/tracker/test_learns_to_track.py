"""The tracker learns to track: trained from scratch on analytic moving textures (a random texture under
translation and rotation, 0.2 to 3 px and up to 3 degrees per step) within 600 steps, it follows held-out
clips to under a pixel. The earlier design (an encoder whose norms read the whole map, dot-product
correlation, every window step starting at the query) stayed at zero motion's error on this check
(docs/tracker.md, "Features that match")."""

import pytest
import torch

from eventkubric.tracker.checkpoint import load_checkpoint
from eventkubric.tracker.config import load_tracker_config
from eventkubric.tracker.evaluate import mean_error_px
from eventkubric.tracker.synthetic import RigidTextureDataset
from eventkubric.tracker.train import train
from eventkubric.tracker.variants import build_tracker

SIZE, STEPS, TRAIN_STEPS = 48, 8, 600


def clips(count: int, seed: int, twins: bool) -> RigidTextureDataset:
    return RigidTextureDataset(num_samples=count, num_steps=STEPS, height=SIZE, width=SIZE, num_tracks=16,
                               seed=seed, twins=twins)


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    torch.set_num_threads(1)  # the tiny model's ops are small: one thread is fastest on a busy machine
    cfg = load_tracker_config("train_tiny", [f"train.steps={TRAIN_STEPS}", f"train.checkpoint_every={TRAIN_STEPS}",
                                             "train.log_every=100"])
    run = tmp_path_factory.mktemp("rigid")
    train(cfg, clips(256, 0, cfg.data.twins), run, progress=False)
    model = build_tracker(cfg.model)
    model.load_state_dict(load_checkpoint(run / "checkpoints" / "last.pt")["model"])
    return model


def test_trained_from_scratch_it_tracks_held_out_rigid_textures_to_under_a_pixel(trained):
    held_out = clips(16, 1, False)
    assert mean_error_px(None, held_out) > 4.0  # the clips move: standing still is far off
    assert mean_error_px(trained, held_out) < 1.0
