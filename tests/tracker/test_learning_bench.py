"""`eventkubric bench learning --quick`: generated data (the real pipeline), disjoint training and test
splits, one trained tracker per size (and the published model once) scored beside both baselines, on
held-out samples of another size, on frames beside events, the analytic check, and the curve written as
a PNG."""

import json

import numpy as np
import pytest
import torch

from eventkubric import cli
from eventkubric.bench import learning
from eventkubric.bench.frame_items import FrameItems
from eventkubric.bench.learning import FULL, METRICS, QUICK, _dataset, data_root, sized, transfer_root
from eventkubric.contract.codecs import read_frames
from eventkubric.contract.layout import read_split
from eventkubric.contract.sample_file import open_sample
from eventkubric.contract.schema import RADIANCE, RGB
from eventkubric.tracker.evaluate import constant_velocity, zero_motion


@pytest.fixture(scope="module")
def quick_run(tmp_path_factory):
    """The quick bench, run once: its data folder, its JSON file and its result."""
    work = tmp_path_factory.mktemp("learning")
    root, out = work / "data", work / "learning.json"
    with pytest.MonkeyPatch.context() as patch:
        patch.setenv("EVENTKUBRIC_LEARNING_DATA", str(root))
        assert cli.main(["bench", "learning", "--quick", "--json", "--out", str(out)]) == 0
    return root, out, json.loads(out.read_text())


def test_quick_learning_bench_trains_on_generated_data_and_plots(quick_run):
    root, out, result = quick_run
    assert out.with_suffix(".png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert len(list((root / "samples").glob("sample_*.h5"))) == QUICK.test + max(QUICK.sizes)
    test = {i for i, _ in read_split(root, "learning_test")}
    for size in QUICK.sizes:
        train = {i for i, _ in read_split(root, f"learning_train_{size}")}
        assert len(train) == size and not train & test
    assert [c["train_samples"] for c in result["curve"]] == list(QUICK.sizes)
    made = json.loads((root / "dataset.json").read_text())["config"]  # rendered as the paper preset renders
    assert (made["render"]["samples"], made["render"]["denoise"], made["upsample"]["interpolator"]) == (64, True, "exact")
    item = _dataset(root, "learning_test", QUICK, 0, False)[0]  # as the bench scores it
    assert item["representations"].shape[0] == QUICK.frames
    assert item["num_events"][0] > 0  # the lead-in frames give the first tracked step events to read
    for name in METRICS:
        for point in result["curve"]:
            assert 0 <= point[name]["min"] <= point[name]["mean"] <= point[name]["max"] <= 1
        assert all(0 <= baseline[name] <= 1 for baseline in result["baselines"].values())
    assert set(result["baselines"]) == {"zero_motion", "constant_velocity"}
    references = {"image_lucas_kanade", "event_lucas_kanade"}  # on the test items' rendered frames, event stacks
    assert set(result["references"]) == references
    assert all(0 <= result["references"][ref][name] <= 1 for ref in references for name in METRICS)
    etap = result["etap"]  # the published model, trained at a small size and scored like the others
    assert etap["train_samples"] == QUICK.etap_size and all(0 <= etap[name] <= 1 for name in METRICS)
    transfer = result["transfer"]  # the largest set's runs on samples rendered at another size
    other = transfer_root(root, QUICK.transfer_size)
    with open_sample(next((other / "samples").glob("sample_*.h5"))) as h5:
        assert h5[RGB.key].shape[1:3] == (QUICK.transfer_size, QUICK.transfer_size)
    assert len(transfer["per_seed"]) == len(QUICK.seeds) and set(transfer["references"]) == references
    assert transfer["baselines"]["zero_motion"] != result["baselines"]["zero_motion"]  # another test set
    frames = result["frames_vs_events"]  # the same tracker on the rendered frames of the same samples
    assert frames["train_samples"] == QUICK.frames_size
    assert frames["events"]["per_seed"] == next(c for c in result["curve"]
                                                 if c["train_samples"] == QUICK.frames_size)["per_seed"]
    assert all(0 <= frames["frames"][name]["mean"] <= 1 for name in METRICS)
    analytic = result["analytic"]  # the analytic check: rigid textures, scored beside its own baselines
    assert (analytic["train_clips"], analytic["steps"]) == (QUICK.analytic_clips, QUICK.analytic_steps)
    assert analytic["zero_motion_mean_error_px"] > 0 and analytic["mean_error_px"] > 0


def test_a_part_that_fails_late_leaves_every_finished_part_in_the_out_file(quick_run, tmp_path, monkeypatch):
    """The full plan takes about an hour: the parts that finished before a failure stay on disk."""
    root = quick_run[0]
    monkeypatch.setenv("EVENTKUBRIC_LEARNING_DATA", str(root))  # the fixture's data: gen only resumes

    def fails(*args, **kwargs):
        raise RuntimeError("the last part failed")

    monkeypatch.setattr(learning, "train_analytic", fails)
    out = tmp_path / "learning.json"
    with pytest.raises(RuntimeError, match="the last part failed"):
        learning.run_benchmark(quick=True, out=out)
    partial = json.loads(out.read_text())
    assert partial["finished"] is False and "analytic" not in partial
    assert [c["train_samples"] for c in partial["curve"]] == list(QUICK.sizes)
    assert {"transfer", "frames_vs_events", "etap"} <= set(partial)
    assert quick_run[2]["finished"] is True


def test_frame_items_hold_each_steps_log_frame_and_the_twin_mirrors_it(quick_run):
    """The frames-vs-events comparison's items: step s holds the log luminance of the item's frame s in
    every channel, and the twin's step j that of frame time_index[j], turned as the loader turns events."""
    root = quick_run[0]
    dataset = _dataset(root, "learning_test", QUICK, 0, True)
    item = FrameItems(dataset)[0]
    path = dict(dataset.entries)[int(item["index"])]
    with open_sample(path) as h5:
        radiance = read_frames(h5[RADIANCE.key], item["frames"].numpy())
    grey = np.log(radiance.astype(np.float64) @ [0.2126, 0.7152, 0.0722] + 1e-3)
    expected = (grey - grey.mean()) / grey.std()
    stack = item["representations"].numpy()
    assert np.allclose(stack, expected[:, None], atol=1e-3)
    twin = np.rot90(stack[item["twin_time_index"].numpy()], int(item["twin_rotation"]), axes=(-2, -1))
    assert np.array_equal(item["twin_representations"].numpy(), twin)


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


@pytest.mark.parametrize("argv, message", [
    (["bench", "render", "--sizes", "8"], "--sizes applies to 'eventkubric bench learning' only"),
    (["bench", "learning", "--sizes", "0", "8"], "--sizes must be increasing and at least 1, got 0 8"),
    (["bench", "learning", "--sizes", "32", "8"], "--sizes must be increasing and at least 1, got 32 8"),
    (["bench", "learning", "--sizes", "8", "999999"], "--sizes: at most 999968 training samples"),
])
def test_bad_learning_sizes_exit_2_with_one_line(capfd, argv, message):
    assert cli.main(argv) == 2
    err = capfd.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1


def test_learning_sizes_replace_the_plans_and_keep_its_frames_run_among_them():
    assert sized(FULL, None) == FULL
    three = sized(FULL, [8, 32, 128])
    assert three.sizes == (8, 32, 128) and three.frames_size == 128 and three.test == FULL.test
    assert sized(FULL, [4, 16]).frames_size == 16


def test_a_folder_made_for_more_samples_is_read_as_it_is(tmp_path, monkeypatch):
    """gen never shrinks a dataset, so `--sizes` below what a folder was made for must not call it."""
    from eventkubric.bench import learning
    from eventkubric.contract.layout import sample_path

    for index in range(3):
        sample_path(tmp_path, index).parent.mkdir(parents=True, exist_ok=True)
        sample_path(tmp_path, index).write_bytes(b"")
    monkeypatch.setattr(learning, "run_tied", lambda *a, **k: pytest.fail("gen was called"))
    assert learning.generate(tmp_path, QUICK, 3) == 0.0
    called = []
    monkeypatch.setattr(learning, "run_tied", lambda *a, **k: called.append(a) or type("Done", (), {"returncode": 0})())
    learning.generate(tmp_path, QUICK, 4)  # one missing: gen completes the folder
    assert called and "--num-samples" in called[0][0] and "4" in called[0][0]


def test_a_folder_made_for_more_samples_with_one_missing_is_completed_to_its_count(quick_run, tmp_path):
    """`--sizes` below what a folder was made for, with a sample missing: gen is asked for the folder's
    own count (asking for fewer, gen refuses to shrink the dataset and the bench failed)."""
    import shutil

    from eventkubric.contract.layout import sample_path

    root = tmp_path / "data"
    shutil.copytree(quick_run[0], root)
    made_for = json.loads((root / "dataset.json").read_text())["num_samples"]
    sample_path(root, 0).unlink()
    assert learning.generate(root, QUICK, made_for - 1) > 0
    assert all(sample_path(root, index).exists() for index in range(made_for))
    assert json.loads((root / "dataset.json").read_text())["status"] == "complete"
