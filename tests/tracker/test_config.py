"""Tracker configs: the shipped TOML files, overrides, and one rejection per kind of bad input."""

import pytest

from eventkubric.config.settings import preset_names
from eventkubric.errors import ConfigError
from eventkubric.tracker.config import load_tracker_config, tracker_config_from_dict
from eventkubric.tracker.train import peak_lr


def test_paper_config_has_the_paper_values():
    cfg = load_tracker_config("train_etap")
    assert (cfg.train.lr, cfg.train.weight_decay) == (5e-4, 1e-4)
    assert (cfg.loss.track_weight, cfg.loss.visibility_weight, cfg.loss.alignment_weight) == (0.1, 1.0, 0.1)
    assert (cfg.model.window, cfg.model.stride) == (8, 4)
    assert (cfg.model.train_iterations, cfg.model.eval_iterations) == (4, 6)
    assert (cfg.model.feature_dim, cfg.model.pyramid_levels, cfg.model.in_channels) == (128, 4, 10)


def test_names_paths_and_overrides(tmp_path):
    assert load_tracker_config("tiny").model.hidden_dim == load_tracker_config("train_tiny").model.hidden_dim
    path = tmp_path / "mine.toml"
    path.write_text("[train]\nsteps = 7\n[data.options]\nnum_steps = 12\n")
    cfg = load_tracker_config(path, ["loss.fa_start_step=5", "data.options.traj_per_sample=64"])
    assert cfg.train.steps == 7 and cfg.loss.fa_start_step == 5
    assert cfg.data.options == {"num_steps": 12, "traj_per_sample": 64}
    assert tracker_config_from_dict(cfg.to_dict()) == cfg
    assert not any(name.startswith("train_") for name in preset_names())


@pytest.mark.parametrize("overrides, message", [
    (["model.hidden"], "key=value"),
    (["model.hidden=3"], "model.hidden"),
    (["train.lr=-1"], "train.lr"),
    (["train.lr_batch=-2"], "train.lr_batch"),
    (["train.steps=ten"], "train.steps"),
    (["loss.iteration_gamma=1.5"], "loss.iteration_gamma"),
    (["train.device=tpu"], "train.device"),
    (["data.options=3"], "data.options"),
    (["model.variant=cotracker"], "model.variant"),
    (["model.variant=etap", "model.stride=2"], "half their length"),
    (["model.trajectory_degree=12"], "model.trajectory_degree"),  # a path with as many terms as steps
    (["model.trajectory_degree=-1"], "model.trajectory_degree"),
    (["model.chain=peak"], "model.chain"),
    (["model.align_on=frames"], "model.align_on"),
])
def test_bad_values_are_rejected_with_the_key(overrides, message):
    with pytest.raises(ConfigError, match=message):
        load_tracker_config("train_tiny", overrides)


def test_missing_and_broken_files(tmp_path):
    with pytest.raises(ConfigError, match="does not exist"):
        load_tracker_config(tmp_path / "none.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("[train\n")
    with pytest.raises(ConfigError, match="not valid TOML"):
        load_tracker_config(bad)


def test_lr_batch_scales_the_peak_lr_to_the_global_batch():
    cfg = load_tracker_config("train_tiny", ["train.lr=5e-4", "train.batch_size=2"])
    assert peak_lr(cfg) == 5e-4  # lr_batch 0: as given
    cfg.train.lr_batch = 32
    assert peak_lr(cfg) == pytest.approx(5e-4 * 2 / 32) and peak_lr(cfg, world_size=4) == pytest.approx(5e-4 / 4)
