"""`eventkubric bench learning --quick`: generated data (the real pipeline), disjoint training and test
splits, one trained tracker per size (and the published model once) scored beside both baselines, and
the curve written as a PNG."""

import json

import numpy as np
import torch

from eventkubric import cli
from eventkubric.bench.learning import METRICS, QUICK, _dataset, data_root
from eventkubric.contract.layout import read_split
from eventkubric.tracker.evaluate import constant_velocity, zero_motion


def test_quick_learning_bench_trains_on_generated_data_and_plots(tmp_path, monkeypatch):
    root = tmp_path / "data"
    monkeypatch.setenv("EVENTKUBRIC_LEARNING_DATA", str(root))
    out = tmp_path / "learning.json"
    assert cli.main(["bench", "learning", "--quick", "--json", "--out", str(out)]) == 0
    result = json.loads(out.read_text())
    assert out.with_suffix(".png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert len(list((root / "samples").glob("sample_*.h5"))) == QUICK.test + max(QUICK.sizes)
    test = {i for i, _ in read_split(root, "learning_test")}
    for size in QUICK.sizes:
        train = {i for i, _ in read_split(root, f"learning_train_{size}")}
        assert len(train) == size and not train & test
    assert [c["train_samples"] for c in result["curve"]] == list(QUICK.sizes)
    item = _dataset(root, "learning_test", QUICK, 0, False)[0]  # as the bench scores it
    assert item["representations"].shape[0] == QUICK.frames
    assert item["num_events"][0] > 0  # the lead-in frames give the first tracked step events to read
    for name in METRICS:
        for point in result["curve"]:
            assert 0 <= point[name]["min"] <= point[name]["mean"] <= point[name]["max"] <= 1
        assert all(0 <= baseline[name] <= 1 for baseline in result["baselines"].values())
    assert set(result["baselines"]) == {"zero_motion", "constant_velocity"}
    assert set(result["references"]) == {"image_lucas_kanade"}  # on the test items' rendered frames
    assert all(0 <= result["references"]["image_lucas_kanade"][name] <= 1 for name in METRICS)
    etap = result["etap"]  # the published model, trained at a small size and scored like the others
    assert etap["train_samples"] == QUICK.etap_size and all(0 <= etap[name] <= 1 for name in METRICS)
    control = result["control"]  # the positive control: moving spots, scored beside its own baselines
    assert (control["train_clips"], control["steps"]) == (QUICK.control_clips, QUICK.control_steps)
    assert set(control["baselines"]) == {"zero_motion", "constant_velocity"}
    assert all(0 <= control["model"][name] <= 1 for name in METRICS)
    assert control["baselines"]["zero_motion"] != result["baselines"]["zero_motion"]  # not the generated test set


def test_constant_velocity_extrapolates_the_first_two_steps_from_the_query():
    steps = torch.arange(5, dtype=torch.float32)
    tracks = torch.stack([10 + 2 * steps, 20 - steps], dim=-1)[None, :, None]  # one track, [1, 5, 1, 2]
    tracks = torch.cat([tracks, tracks + 1], dim=2)
    queries = torch.tensor([[[0.0, 10.0, 20.0], [2.0, 15.0, 19.0]]])  # the second queried at step 2
    pred, visible = constant_velocity({"queries": queries, "tracks": tracks})
    assert torch.allclose(pred[0, :, 0], tracks[0, :, 0])  # linear motion is extrapolated exactly
    assert torch.allclose(pred[0, 2:, 1], tracks[0, 2:, 1])
    assert torch.equal(pred[0, :2, 1], queries[0, 1, 1:].expand(2, 2))  # holds still before its query
    assert visible.all()
    still, _ = zero_motion({"queries": queries, "tracks": tracks})
    assert np.allclose(still[0, :, 0].numpy(), [10.0, 20.0])


def test_a_relative_data_folder_is_the_callers(tmp_path, monkeypatch):
    """gen runs in a subprocess; the folder it is handed must be the one the user named from their cwd."""
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("EVENTKUBRIC_LEARNING_DATA", "data/learning")
    assert data_root(quick=False) == tmp_path / "data" / "learning"
