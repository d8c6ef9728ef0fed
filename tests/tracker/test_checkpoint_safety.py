"""Checkpoints are read with weights_only=True: a crafted pickle is refused and its code never runs."""

import random

import numpy as np
import pytest
import torch

from eventkubric import cli
from eventkubric.errors import InputError
from eventkubric.tracker.checkpoint import load_checkpoint, restore_rng, rng_state
from eventkubric.tracker.synthetic import MovingBlobsDataset
from eventkubric.tracker.train import train


class _CreatesFile:
    """Unpickling this calls open(path, 'w'): a stand-in for any code a crafted checkpoint could run."""

    def __init__(self, path):
        self.path = str(path)

    def __reduce__(self):
        return open, (self.path, "w")


def _crafted(tmp_path):
    victim = tmp_path / "created_by_unpickling"
    path = tmp_path / "last.pt"
    torch.save({"format": 1, "model": _CreatesFile(victim), "config": {}, "step": 0}, path)
    return path, victim


def test_crafted_checkpoint_is_refused_by_evaluate_with_one_line(tmp_path, capsys):
    path, victim = _crafted(tmp_path)
    assert cli.main(["evaluate", "--checkpoint", str(path), "--data", "synthetic:1"]) == 2
    err = capsys.readouterr().err.strip()
    assert "refused" in err and "run code" in err and len(err.splitlines()) == 1
    assert not victim.exists()


def test_crafted_checkpoint_is_refused_on_resume(tiny_config, tmp_path):
    run = tmp_path / "run"
    (run / "checkpoints").mkdir(parents=True)
    crafted, victim = _crafted(tmp_path)
    (run / "checkpoints" / "last.pt").write_bytes(crafted.read_bytes())
    with pytest.raises(InputError, match="refused"):
        train(tiny_config, MovingBlobsDataset(num_samples=1), run, progress=False)
    assert not victim.exists()


def test_rng_state_is_plain_tensors_and_restores_every_generator(tmp_path):
    path = tmp_path / "rng.pt"
    torch.save({"format": 1, "model": {}, "rng": rng_state()}, path)
    expected = (random.random(), np.random.random(), torch.rand(1).item())
    restore_rng(load_checkpoint(path)["rng"])  # weights_only=True load
    assert (random.random(), np.random.random(), torch.rand(1).item()) == expected
