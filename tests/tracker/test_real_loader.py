"""End to end through the real loader: blob scenes -> ESIM events -> sample files -> EventKubricDataset
-> tiny tracker training and evaluation (train and evaluate commands included)."""

import json

import numpy as np
import pytest

from eventkubric import cli
from eventkubric.bench.synthetic_samples import write_sample_file
from eventkubric.contract.conventions import EVENT_DTYPE, frame_timestamps
from eventkubric.events import simulate_events
from eventkubric.loader import EventKubricDataset
from eventkubric.seeding import stage_rng
from eventkubric.tracker.checkpoint import load_checkpoint
from eventkubric.tracker.evaluate import evaluate
from eventkubric.tracker.model import EtapStyleTracker
from eventkubric.tracker.synthetic import BlobScene
from eventkubric.tracker.train import read_log, train

FPS, FRAMES, SIZE, SUBSTEPS = 48.0, 16, 32, 8


def _write_blob_sample(path, index):
    """Events simulated with the project's ESIM from the analytic blob scene; tracks exact from it."""
    rng = stage_rng(7, index, "tracker-test")
    scene = BlobScene(rng, SIZE, SIZE, num_blobs=3)
    tracks, visible = scene.tracks(rng, 24, FRAMES)
    ys, xs = np.mgrid[0:SIZE, 0:SIZE].astype(np.float64)
    pixels = np.stack([xs, ys], axis=-1)
    taus = np.arange((FRAMES - 1) * SUBSTEPS + 1) / SUBSTEPS
    log_frames = np.log(np.stack([scene.intensity(pixels, tau) for tau in taus]) + 1e-3)
    times = np.round(taus * 1e6 / FPS).astype(np.int64)
    raw = simulate_events(log_frames.astype(np.float32), times, 0.1, 0.1)
    events = np.empty(len(raw), EVENT_DTYPE)
    for name in ("x", "y", "t", "p"):
        events[name] = raw[name]
    assert np.array_equal(times[::SUBSTEPS], frame_timestamps(FRAMES, FPS)) and len(events) > 1000
    write_sample_file(path, events, tracks.transpose(1, 0, 2), visible.T, height=SIZE, width=SIZE,
                      fps=FPS, index=index)


@pytest.fixture(scope="module")
def blob_root(tmp_path_factory):
    root = tmp_path_factory.mktemp("blobs")
    _write_blob_sample(root / "samples" / "sample_000000.h5", 0)
    (root / "splits").mkdir()
    for split in ("train", "test"):
        (root / "splits" / f"{split}.txt").write_text("0\n")
    return root


def test_tiny_tracker_learns_from_real_loader_items(blob_root, tiny_config, tmp_path):
    cfg = tiny_config
    cfg.train.steps = 40
    cfg.loss.fa_start_step = 20
    options = {"num_steps": 8, "num_events": 3000, "traj_per_sample": 16}
    data = EventKubricDataset(blob_root, "train", with_twin=True, **options)
    item = data[0]
    assert item["representations"].shape == (8, 10, SIZE, SIZE) and "twin_representations" in item
    train(cfg, data, tmp_path, progress=False)
    log = read_log(tmp_path)
    first, last = log[0], log[-5:]
    assert sum(r["total"] for r in last) / 5 < first["total"] / 2  # the matching loss drops fastest
    assert all(r["alignment"] == 0 for r in log[:20]) and all(r["alignment"] > 0 for r in log[20:])
    model = EtapStyleTracker(cfg.model)
    model.load_state_dict(load_checkpoint(tmp_path / "checkpoints" / "last.pt")["model"])
    result = evaluate(model, EventKubricDataset(blob_root, "test", **options))
    assert result["model"]["average_jaccard"] > result["zero_motion"]["average_jaccard"]


def test_commands_run_on_a_dataset_folder(blob_root, tmp_path, capsys):
    run = tmp_path / "run"
    sets = ["--set", "train.steps=2", "--set", "data.options.num_steps=8",
            "--set", "data.options.num_events=3000", "--set", "data.options.traj_per_sample=16"]
    assert cli.main(["train", "--config", "train_tiny", "--data", str(blob_root), "--out", str(run),
                     "--no-progress", *sets]) == 0
    assert [r["step"] for r in read_log(run)] == [1, 2]
    assert cli.main(["evaluate", "--checkpoint", str(run / "checkpoints" / "last.pt"),
                     "--data", str(blob_root), "--split", "test", "--out", str(tmp_path / "m.json")]) == 0
    assert json.loads((tmp_path / "m.json").read_text())["num_videos"] == 1
    capsys.readouterr()
    assert cli.main(["train", "--config", "train_tiny", "--data", str(blob_root), "--out", str(tmp_path / "r2"),
                     "--set", "data.options.no_such_option=1"]) == 2
    assert "data.options" in capsys.readouterr().err


def test_training_on_compact_items_gives_the_same_losses(blob_root, tiny_config, tmp_path):
    """The training step normalises int16 counts on its device exactly as the loader would have."""
    tiny_config.train.steps = 3
    options = {"num_steps": 8, "num_events": 3000, "traj_per_sample": 16, "with_twin": True}
    logs = []
    for compact in (False, True):
        train(tiny_config, EventKubricDataset(blob_root, "train", compact=compact, **options),
              tmp_path / str(compact), progress=False)
        logs.append([{k: v for k, v in row.items() if k != "seconds"} for row in read_log(tmp_path / str(compact))])
    assert len(logs[0]) > 0 and logs[0] == logs[1]
