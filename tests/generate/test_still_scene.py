"""A scene that makes no events (nothing moves) is a valid sample for every tool that reads samples.

It is also the determinism check at the far end: a still camera over objects at rest gives 0 events.
"""

from __future__ import annotations

import os

import h5py
import numpy as np

from eventkubric.cli import main
from eventkubric.contract.event_window import read_events
from eventkubric.loader import EventKubricDataset

STILL = ["--set", "scene.dynamic_objects=[0,0]", "--set", "scene.camera.linear_probability=1.0",
         "--set", "scene.camera.max_linear_move=0.0"]


def test_a_still_scene_is_a_valid_sample_with_no_events_through_every_tool(gen, tmp_path, capsys):
    out = tmp_path / "still"
    gen.run(out, 1, *gen.fast, *STILL)
    sample = out / "samples" / "sample_000000.h5"
    assert len(read_events(sample)) == 0
    with h5py.File(sample) as h5:
        assert int(h5.attrs["num_events"]) == 0 and h5["tracks/points"].shape[0] > 0
    assert main(["validate", str(out)]) == 0

    made = gen.hashes(out)
    os.truncate(sample, 10_000)
    assert main(["validate", str(out), "--repair"]) == 0
    assert "content equals the recorded digests" in capsys.readouterr().out and gen.hashes(out) == made

    for compact in (False, True):
        item = EventKubricDataset(out, "train", num_steps=2, num_events=16, traj_per_sample=4,
                                  compact=compact)[0]
        assert item["representations"].abs().sum() == 0 and item["num_events"].sum() == 0

    for fmt, suffix in (("evt3", "raw"), ("aedat4", "aedat4"), ("dsec", "h5")):
        assert main(["export", str(out), str(tmp_path / fmt), "--format", fmt]) == 0
        assert (tmp_path / fmt / f"sample_000000.{suffix}").is_file()
    with h5py.File(tmp_path / "dsec" / "sample_000000.h5") as h5:
        assert h5["events/t"].shape == (0,)

    assert main(["export-etap", str(out), str(tmp_path / "etap")]) == 0
    chunks = sorted((tmp_path / "etap").glob("*/sample_000000/events/*.npz"))
    assert chunks and all(len(np.load(chunk)["t"]) == 0 for chunk in chunks)

    assert gen.cli("stats", str(out), "--out", str(tmp_path / "stats")).returncode == 0
    assert len(list((tmp_path / "stats").glob("*.png"))) == 5
    assert gen.cli("preview", str(sample), "--out", str(tmp_path / "still.mp4")).returncode == 0
    assert (tmp_path / "still.mp4").stat().st_size > 0
