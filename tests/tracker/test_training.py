"""Training on CPU: a tiny model overfits one sample, resume is exact, L_fa switches on, CLI round trip."""

import json

import pytest

from eventkubric import cli
from eventkubric.errors import ConfigError, InputError
from eventkubric.tracker.checkpoint import load_checkpoint
from eventkubric.tracker.evaluate import evaluate
from eventkubric.tracker.model import EtapStyleTracker
from eventkubric.tracker.synthetic import MovingBlobsDataset
from eventkubric.tracker.train import read_log, train
from tests.killed_writer import killed_write


def test_tiny_model_overfits_one_sample_and_beats_zero_motion(tiny_config, tmp_path):
    cfg = tiny_config
    cfg.train.steps = 40
    cfg.loss.alignment_weight = 0.0
    data = MovingBlobsDataset(num_samples=1, num_steps=8, num_tracks=16, seed=0)
    train(cfg, data, tmp_path, progress=False)
    log = read_log(tmp_path)
    assert [row["step"] for row in log] == list(range(1, 41))
    first, last = log[0], log[-5:]
    mean = lambda key: sum(r[key] for r in last) / len(last)  # noqa: E731
    assert mean("total") < first["total"] / 2.5
    assert mean("track") < first["track"] / 1.25
    model = EtapStyleTracker(cfg.model)
    model.load_state_dict(load_checkpoint(tmp_path / "checkpoints" / "last.pt")["model"])
    result = evaluate(model, data)
    assert result["model"]["average_jaccard"] > result["zero_motion"]["average_jaccard"] + 0.05
    assert result["model"]["occlusion_accuracy"] > result["zero_motion"]["occlusion_accuracy"]


def test_resumed_run_continues_with_the_same_losses(tiny_config, tmp_path):
    cfg = tiny_config
    cfg.train.steps = 6
    cfg.train.checkpoint_every = 100
    cfg.loss.fa_start_step = 3
    data = MovingBlobsDataset(num_samples=2, num_steps=8, num_tracks=8, twins=True, seed=1)
    train(cfg, data, tmp_path / "straight", progress=False)
    train(cfg, data, tmp_path / "resumed", stop_after=3, progress=False)
    assert load_checkpoint(tmp_path / "resumed" / "checkpoints" / "last.pt")["step"] == 3
    leftover = killed_write(tmp_path / "resumed" / "checkpoints" / "last.pt")  # a run killed mid-save
    train(cfg, data, tmp_path / "resumed", progress=False)
    assert not leftover.exists() and [p.name for p in (tmp_path / "resumed" / "checkpoints").iterdir()] == [
        "last.pt"]
    straight, resumed = read_log(tmp_path / "straight"), read_log(tmp_path / "resumed")
    assert [r["step"] for r in resumed] == list(range(1, 7))
    for a, b in zip(straight, resumed):
        for key in ("total", "track", "visibility", "alignment", "lr", "epoch"):
            assert a[key] == pytest.approx(b[key], rel=1e-6, abs=1e-7), (a["step"], key)
    # L_fa is off before fa_start_step and on afterwards (the twins are there)
    assert [r["alignment"] > 0 for r in straight] == [False] * 3 + [True] * 3
    cfg.train.lr = 1e-3
    with pytest.raises(ConfigError, match="different config"):
        train(cfg, data, tmp_path / "resumed", progress=False)


def test_too_small_dataset_is_rejected(tiny_config, tmp_path):
    tiny_config.train.batch_size = 4
    with pytest.raises(InputError, match="batch_size"):
        train(tiny_config, MovingBlobsDataset(num_samples=2), tmp_path, progress=False)


def test_train_and_evaluate_commands(tmp_path, capsys):
    run = tmp_path / "run"
    assert cli.main(["train", "--config", "train_tiny", "--data", "synthetic:2", "--out", str(run),
                     "--set", "train.steps=2", "--no-progress"]) == 0
    assert (run / "checkpoints" / "last.pt").is_file() and (run / "config.json").is_file()
    assert cli.main(["evaluate", "--checkpoint", str(run / "checkpoints" / "last.pt"),
                     "--data", "synthetic:1", "--split", "test"]) == 0
    result = json.loads((run / "checkpoints" / "eval_test.json").read_text())
    assert {"model", "zero_motion"} <= set(result) and result["step"] == 2
    assert "average_jaccard" in capsys.readouterr().out


@pytest.mark.parametrize("argv, message", [
    (["train", "--config", "train_tiny", "--data", "/no/such/dir", "--out", "RUN"], "is not a folder"),
    (["train", "--config", "train_tiny", "--data", "synthetic:x", "--out", "RUN"], "synthetic:N"),
    (["train", "--config", "train_tiny", "--data", "synthetic:1", "--out", "RUN", "--set", "model.size=3"],
     "model.size"),
    (["train", "--config", "no_such_config", "--data", "synthetic:1", "--out", "RUN"], "does not exist"),
    (["evaluate", "--checkpoint", "missing.pt", "--data", "synthetic:1"], "does not exist"),
    (["evaluate", "--checkpoint", "missing.pt", "--data", "synthetic:1", "--batch-size", "0"], "batch-size"),
])
def test_bad_command_input_is_one_line_and_exit_2(argv, message, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert cli.main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and len(err.splitlines()) == 1


def test_truncated_checkpoint_is_rejected(tmp_path):
    path = tmp_path / "last.pt"
    path.write_bytes(b"not a checkpoint")
    with pytest.raises(InputError, match="cannot be read"):
        load_checkpoint(path)


@pytest.mark.slow
def test_torchrun_ddp_on_cpu_without_code_changes(tmp_path):
    """Two gloo processes through torchrun (about 40 s on 2 shared cores, hence slow)."""
    import os
    import subprocess
    import sys
    from pathlib import Path

    root = Path(__file__).resolve().parents[2]
    env = {**os.environ, "PYTHONPATH": str(root), "OMP_NUM_THREADS": "1"}
    torchrun = Path(sys.executable).with_name("torchrun")
    proc = subprocess.run([str(torchrun), "--standalone", "--nproc_per_node", "2", "-m", "eventkubric", "train",
                           "--config", "train_tiny", "--data", "synthetic:4", "--out", str(tmp_path),
                           "--set", "train.steps=3", "--no-progress"], env=env, capture_output=True, text=True,
                          timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    summary = json.loads(proc.stdout.strip())  # rank 0 alone prints
    assert summary["world_size"] == 2 and summary["step"] == 3
    assert [r["step"] for r in read_log(tmp_path)] == [1, 2, 3]


def test_evaluation_is_per_video_whatever_the_batch_size(tiny_config):
    model = EtapStyleTracker(tiny_config.model)
    data = MovingBlobsDataset(num_samples=3, num_steps=8, num_tracks=8, seed=4)
    one, three = evaluate(model, data, batch_size=1), evaluate(model, data, batch_size=3)
    assert one["num_videos"] == three["num_videos"] == 3
    for name in ("model", "zero_motion"):
        for key, value in one[name].items():
            assert three[name][key] == pytest.approx(value, abs=1e-6), (name, key)


def test_loader_workers_give_the_same_losses(tiny_config, tmp_path):
    cfg = tiny_config
    cfg.train.steps = 2
    data = MovingBlobsDataset(num_samples=2, num_steps=8, num_tracks=8, twins=True, seed=2)
    train(cfg, data, tmp_path / "inline", progress=False)
    cfg.train.num_workers = 1
    train(cfg, data, tmp_path / "worker", progress=False)
    inline, worker = read_log(tmp_path / "inline"), read_log(tmp_path / "worker")
    assert [r["total"] for r in inline] == pytest.approx([r["total"] for r in worker], rel=1e-6)


def test_sampler_shards_ranks_and_starts_mid_epoch():
    from eventkubric.tracker.sampler import ResumableSampler

    ranks = [ResumableSampler(10, seed=3, rank=r, world_size=3) for r in range(3)]
    shards = [list(s) for s in ranks]
    assert all(len(s) == 3 for s in shards) and len(set(sum(shards, []))) == 9  # disjoint, tail dropped
    again = ResumableSampler(10, seed=3, rank=1, world_size=3)
    again.set_position(0, 2)
    assert list(again) == shards[1][2:] and len(again) == 1
    again.set_position(1, 0)
    assert list(again) != shards[1]  # a new permutation per epoch


def test_a_run_from_before_a_config_key_was_added_still_resumes(tiny_config, tmp_path):
    """Checkpoint configs lacking later keys (model.variant, train.init_from) compare with their defaults."""
    from eventkubric.tracker.checkpoint import save_checkpoint

    tiny_config.train.steps = 3
    data = MovingBlobsDataset(num_samples=1, num_steps=8, num_tracks=8)
    train(tiny_config, data, tmp_path, stop_after=2, progress=False)
    path = tmp_path / "checkpoints" / "last.pt"
    state = load_checkpoint(path)
    del state["config"]["model"]["variant"], state["config"]["train"]["init_from"], state["format"]
    save_checkpoint(path, state)
    train(tiny_config, data, tmp_path, progress=False)
    assert [r["step"] for r in read_log(tmp_path)] == [1, 2, 3]
