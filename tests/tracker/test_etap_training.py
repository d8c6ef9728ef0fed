"""Training the exact-ETAP variant (model.variant = "etap"): it fine-tunes given weights with the
paper's losses and FA pairs, resumes exactly, and its checkpoints evaluate as ETAP's; init_from works for
both variants and refuses weights that do not fit in one line.

The ETAP model has fixed widths (45 M parameters); 4 virtual tracks and 2 iterations keep a step at ~1-3 s
on 2 cores. It starts from the conditioned seeded weights (etap_weights.py), whose losses fall smoothly.
"""

import json
from pathlib import Path

import pytest
import torch
from torch.utils.data import default_collate

from eventkubric import cli
from eventkubric.errors import InputError
from eventkubric.tracker.checkpoint import load_checkpoint, save_checkpoint
from eventkubric.tracker.objective import TrainingObjective
from eventkubric.tracker.synthetic import MovingBlobsDataset
from eventkubric.tracker.train import read_log, train
from eventkubric.tracker.variants import build_tracker
from tests.tracker.etap_weights import conditioned_weights

LOSSES = ("total", "track", "visibility", "alignment")
ETAP_LAYOUT = Path(__file__).parent / "fixtures" / "etap_model" / "etap_state_dict_shapes.json"


@pytest.fixture
def etap_config(tiny_config, tmp_path):
    cfg = tiny_config
    cfg.model.variant, cfg.model.num_virtual_tracks, cfg.model.train_iterations = "etap", 4, 2
    cfg.model.window = 8  # ETAP's (the tiny preset's are 12)
    cfg.train.lr = 1e-4
    init = tmp_path / "ETAP_conditioned.pth"
    torch.save(conditioned_weights(build_tracker(cfg.model)), init)  # a plain state dict, as ETAP publishes
    cfg.train.init_from = str(init)
    return cfg


def first_loss(cfg, data, weights) -> float:
    """The objective on the first batch with `weights`, i.e. what step 1 of a run from them logs."""
    tracker = build_tracker(cfg.model)
    tracker.load_state_dict(weights)
    objective = TrainingObjective(tracker, cfg.loss).train()
    with torch.no_grad():
        return objective(default_collate([data[0]]), align=True)["total"].item()


def test_etap_variant_fine_tunes_from_given_weights_and_its_loss_falls(etap_config, tmp_path):
    cfg = etap_config
    cfg.train.steps = 8
    data = MovingBlobsDataset(num_samples=1, num_steps=8, num_tracks=8, twins=True, seed=0)
    train(cfg, data, tmp_path / "run", progress=False)
    log = read_log(tmp_path / "run")
    assert log[0]["total"] == pytest.approx(first_loss(cfg, data, torch.load(cfg.train.init_from)), rel=1e-5)
    last = log[-3:]
    assert sum(r["total"] for r in last) / 3 < log[0]["total"] / 2
    assert all(r["alignment"] > 0 for r in log)  # L_fa on the loader's twins from step 1
    checkpoint = load_checkpoint(tmp_path / "run" / "checkpoints" / "last.pt")
    assert list(checkpoint["model"]) == list(json.loads(ETAP_LAYOUT.read_text()))  # ETAP's keys, in order


def test_etap_variant_resumes_with_the_same_losses_and_evaluates_as_etap(etap_config, tmp_path):
    cfg = etap_config
    cfg.train.steps, cfg.train.checkpoint_every, cfg.loss.fa_start_step = 3, 100, 2
    data = MovingBlobsDataset(num_samples=2, num_steps=8, num_tracks=8, twins=True, seed=1)
    train(cfg, data, tmp_path / "straight", progress=False)
    train(cfg, data, tmp_path / "resumed", stop_after=2, progress=False)
    train(cfg, data, tmp_path / "resumed", progress=False)
    straight, resumed = read_log(tmp_path / "straight"), read_log(tmp_path / "resumed")
    assert [r["step"] for r in resumed] == [1, 2, 3]
    for a, b in zip(straight, resumed):
        for key in (*LOSSES, "lr"):
            assert a[key] == pytest.approx(b[key], rel=1e-6, abs=1e-7), (a["step"], key)
    assert [r["alignment"] > 0 for r in straight] == [False, False, True]
    checkpoint = tmp_path / "straight" / "checkpoints" / "last.pt"
    assert cli.main(["evaluate", "--checkpoint", str(checkpoint), "--data", "synthetic:1", "--device", "cpu"]) == 0
    result = json.loads(checkpoint.with_name("eval_test.json").read_text())
    assert result["variant"] == "etap" and result["step"] == 3 and "average_jaccard" in result["model"]


def test_etap_style_starts_from_a_checkpoint_given_as_init_from(tiny_config, tmp_path):
    cfg = tiny_config
    cfg.train.steps = 1
    data = MovingBlobsDataset(num_samples=1, num_steps=8, num_tracks=8, twins=True, seed=3)
    torch.manual_seed(5)
    weights = build_tracker(cfg.model).state_dict()
    save_checkpoint(tmp_path / "start.pt", {"config": cfg.to_dict(), "model": weights, "step": 0})
    cfg.train.init_from = str(tmp_path / "start.pt")
    train(cfg, data, tmp_path / "run", progress=False)
    assert read_log(tmp_path / "run")[0]["total"] == pytest.approx(first_loss(cfg, data, weights), rel=1e-5)


def test_init_from_weights_that_do_not_fit_is_one_line(tiny_config, tmp_path):
    etap_like = tmp_path / "etap_like.pth"
    torch.save({"fnet.conv1.weight": torch.zeros(64, 10, 7, 7),
                "updateformer.virtual_tracks": torch.zeros(1, 64, 1, 384)}, etap_like)
    data = MovingBlobsDataset(num_samples=1, num_steps=8, num_tracks=8)
    tiny_config.train.init_from = str(etap_like)
    with pytest.raises(InputError, match='set model.variant = "etap"'):
        train(tiny_config, data, tmp_path / "style", progress=False)
    tiny_config.model.variant, tiny_config.model.window = "etap", 8
    with pytest.raises(InputError, match="does not fit model.variant 'etap'") as error:
        train(tiny_config, data, tmp_path / "etap", progress=False)
    assert len(str(error.value).splitlines()) == 1


def test_published_model_trains_from_etaps_initialisation_with_the_papers_recipe(generated_root, tiny_config,
                                                                                tmp_path):
    """ETAP's own initialisation (xavier update transformer), the recipe's lr 5e-4 carried from a global
    batch of 32 to batch 1 (train.lr_batch), one-cycle warm-up, clipping: no NaN and a falling track loss
    on a generated sample. Measured (docs/tracker.md): lr 3e-4 unscaled takes the track loss from 18 px
    to 342 px in 7 steps; this recipe from 18 to 10 px in 30."""
    from eventkubric.loader import EventKubricDataset

    cfg = tiny_config
    cfg.model.variant, cfg.model.num_virtual_tracks, cfg.model.train_iterations = "etap", 4, 2
    cfg.model.window = 8  # ETAP's (the tiny preset's are 12)
    cfg.train.lr, cfg.train.lr_batch, cfg.train.steps, cfg.train.checkpoint_every = 5e-4, 32, 30, 1000
    data = EventKubricDataset(generated_root, "train", num_steps=5, num_events=20_000, traj_per_sample=16,
                              with_twin=True)
    train(cfg, data, tmp_path / "run", progress=False)
    log = read_log(tmp_path / "run")
    assert max(r["lr"] for r in log) == pytest.approx(5e-4 / 32, rel=1e-3)
    assert all(torch.isfinite(torch.tensor([r[k] for k in LOSSES])).all() for r in log)
    first, last = sum(r["track"] for r in log[:5]) / 5, sum(r["track"] for r in log[-5:]) / 5
    assert last < 0.8 * first, (first, last)
