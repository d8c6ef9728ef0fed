"""eventkubric-gen end to end with the real stages: validity, determinism across workers, backends and
shards, resume after kill -9, worker crashes, overwrite, and the dataset tools on real output."""

from __future__ import annotations

import json
import os
import random
import signal
import subprocess
import time
from pathlib import Path

import h5py
import hdf5plugin
import numpy as np
import pytest

from eventkubric.contract.schema import ATTR_SPECS
from tests.killed_writer import killed_write

STAGES = ("scene", "simulate", "render", "tracks", "upsample", "events", "pack")


def test_smoke_three_samples_two_workers_validate(smoke_dataset, gen):
    result = gen.cli("validate", str(smoke_dataset))
    assert result.returncode == 0, result.stdout
    assert "PASS: 3/3 samples pass, 0 dataset problems" in result.stdout
    manifest = json.loads((smoke_dataset / "dataset.json").read_text())
    listed = [name for split in ("train", "val", "test")
              for name in (smoke_dataset / "splits" / f"{split}.txt").read_text().split()]
    assert sorted(listed) == [f"sample_{i:06d}.h5" for i in range(3)]
    assert manifest["status"] == "complete" and manifest["counts"]["samples"] == 3
    assert not (smoke_dataset / "work").exists()
    assert (smoke_dataset / "gen.log").read_text().count(": done") == 3
    for name in listed:
        with h5py.File(smoke_dataset / "samples" / name, "r") as h5:
            timings = json.loads(h5.attrs["timings"])
            assert set(timings) == set(STAGES) and all(v >= 0 for v in timings.values())
            assert timings["render"] > 0 and h5.attrs["seed"] == 0 and h5.attrs["index"] == int(name[7:13])
            assert json.loads(h5.attrs["stored_bytes"])["frames"] > 0
            # gen writes every required contract attr, and no attr outside the contract
            assert {a.name for a in ATTR_SPECS if a.required} <= set(h5.attrs) <= {a.name for a in ATTR_SPECS}
            assert manifest["samples"][name[:-3]]["split"] == h5.attrs["split"]
    hashes = gen.hashes(smoke_dataset)
    assert len(set(hashes.values())) == 3  # different indices, different scenes


def test_same_seed_same_sample_in_process_and_in_a_shard(smoke_dataset, gen, tmp_path):
    out = tmp_path / "again"
    gen.run(out, 3, "--shard", "0/3")  # one worker, in-process; only index 0
    assert list(gen.hashes(out)) == ["sample_000000.h5"]
    assert gen.hashes(out)["sample_000000.h5"] == gen.hashes(smoke_dataset)["sample_000000.h5"]


@pytest.mark.ray
def test_ray_backend_equals_local(smoke_dataset, gen, tmp_path):
    pytest.importorskip("ray")
    out = tmp_path / "ray"
    gen.run(out, 3, "--backend", "ray", "--shard", "2/3")
    assert gen.hashes(out)["sample_000002.h5"] == gen.hashes(smoke_dataset)["sample_000002.h5"]


def test_rerun_of_a_complete_dataset_changes_nothing(smoke_dataset, gen):
    before = {p.name: p.stat().st_mtime_ns for p in (smoke_dataset / "samples").iterdir()}
    result = gen.run(smoke_dataset, 3, "--workers", "2")
    assert "0 made, 3 already there" in result.stdout
    assert {p.name: p.stat().st_mtime_ns for p in (smoke_dataset / "samples").iterdir()} == before


def test_kill_at_random_moments_then_resume(gen, tmp_path):
    out = tmp_path / "killed"
    rng = random.Random(4)
    for _ in range(3):
        process = subprocess.Popen(gen.command(out, 3, "--workers", "2", *gen.fast), env=gen.env(),
                                   start_new_session=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        deadline = time.monotonic() + 120
        while not list((out / "work").glob("sample_*/work.h5")) and time.monotonic() < deadline \
                and process.poll() is None:
            time.sleep(0.05)  # until some sample is mid-render, then a random moment later
        time.sleep(rng.uniform(0.0, 2.0))
        os.killpg(process.pid, signal.SIGKILL)
        process.wait()
        for path in (out / "samples").glob("*"):
            assert path.name.startswith("sample_") and path.suffix == ".h5"
            with h5py.File(path, "r") as h5:  # anything under a final name is complete
                assert "tracks/points" in h5 and "timings" in h5.attrs
    # and, whatever moments the kills hit, a manifest and a split file killed mid-write
    leftovers = [killed_write(out / "dataset.json"), killed_write(out / "splits" / "train.txt")]
    gen.run(out, 3, "--workers", "2", *gen.fast)
    result = gen.cli("validate", str(out))
    assert result.returncode == 0 and "PASS: 3/3" in result.stdout, result.stdout
    assert not any(path.exists() for path in leftovers)
    left = sorted(str(p.relative_to(out)) for p in out.rglob("*"))
    assert left == ["dataset.json", "gen.log", "samples", *(f"samples/sample_00000{i}.h5" for i in range(3)),
                    "splits", "splits/test.txt", "splits/train.txt", "splits/val.txt", "stages.log"], left
    straight = tmp_path / "straight"
    gen.run(straight, 3, *gen.fast)  # uninterrupted, one worker
    assert gen.hashes(out) == gen.hashes(straight)


def _worker_pids(parent: int) -> list[int]:
    children = Path(f"/proc/{parent}/task/{parent}/children").read_text().split()
    return [int(pid) for pid in children if b"spawn_main" in Path(f"/proc/{pid}/cmdline").read_bytes()]


def test_dead_worker_is_recorded_failed_without_stopping_the_others_then_rerun_completes(gen, tmp_path):
    out = tmp_path / "fail"
    options = ("--workers", "2", "--set", "dataset.max_retries=0", *gen.fast)
    process = subprocess.Popen(gen.command(out, 3, *options), env=gen.env(), stdout=subprocess.PIPE,
                               stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 180
    while time.monotonic() < deadline and process.poll() is None:
        if list((out / "work").glob("sample_*/work.h5")) and _worker_pids(process.pid):
            os.kill(_worker_pids(process.pid)[0], signal.SIGKILL)  # as a segfaulting renderer would die
            break
        time.sleep(0.05)
    stdout, _ = process.communicate(timeout=600)
    assert process.returncode == 1 and "1 failed" in stdout, stdout
    manifest = json.loads((out / "dataset.json").read_text())
    assert manifest["counts"]["samples"] == 2 and manifest["counts"]["failed"] == 1
    (failed,) = manifest["failed"].values()
    assert "worker process died" in failed["errors"][0]
    assert gen.cli("validate", str(out)).returncode == 1
    gen.run(out, 3, *options)
    manifest = json.loads((out / "dataset.json").read_text())
    assert (manifest["counts"]["samples"], manifest["counts"]["failed"], manifest["failed"]) == (3, 0, {})
    assert gen.cli("validate", str(out)).returncode == 0


def _blosc_level(dataset: h5py.Dataset) -> int | None:
    plist = dataset.id.get_create_plist()
    filters = [plist.get_filter(i) for i in range(plist.get_nfilters())]
    return next((f[2][4] for f in filters if f[0] == hdf5plugin.BLOSC_ID), None)


def test_overwrite_replaces_a_dataset_made_with_another_config_and_drops_unkept_annotations(gen, tmp_path):
    out = tmp_path / "over"
    gen.run(out, 1, *gen.fast)
    lean = ("--set", 'output.annotations=["depth"]', "--set", "output.compression_level=9")
    refused = gen.run(out, 1, *gen.fast, *lean, check=False)
    assert refused.returncode == 2 and "different settings" in refused.stderr
    gen.run(out, 1, *gen.fast, *lean, "--overwrite")
    with h5py.File(out / "samples" / "sample_000000.h5", "r") as h5:
        assert sorted(h5["frames"]) == ["depth", "rgb", "timestamps"]
        for name in ("frames/depth", "frames/rgb", "tracks/points", "tracks/visible", "tracks/queries"):
            assert _blosc_level(h5[name]) == 9, name  # output.compression_level, tracks included
    assert json.loads((out / "dataset.json").read_text())["config"]["output"]["annotations"] == ["depth"]
    assert gen.cli("validate", str(out)).returncode == 0


def test_corrupted_real_sample_is_detected(smoke_dataset, gen, tmp_path):
    copy = tmp_path / "sample.h5"
    copy.write_bytes((smoke_dataset / "samples" / "sample_000001.h5").read_bytes())
    with h5py.File(copy, "r") as h5:
        info = h5["frames/radiance"].id.get_chunk_info(1)  # rgb is derived from it (format 3)
    with open(copy, "r+b") as handle:
        handle.seek(info.byte_offset + info.size // 2)
        handle.write(os.urandom(min(64, info.size // 2)))
    result = gen.cli("validate", str(copy))
    assert result.returncode == 1 and "FAIL" in result.stdout


def test_preview_export_and_stats_of_real_samples(smoke_dataset, gen, tmp_path):
    import imageio.v2 as imageio

    sample = smoke_dataset / "samples" / "sample_000000.h5"
    video = tmp_path / "preview.mp4"
    assert gen.cli("preview", str(sample), "--out", str(video), "--rgb").returncode == 0
    with h5py.File(sample, "r") as h5:
        frames, tracks = int(h5.attrs["num_frames"]), h5["tracks/points"].shape[0]
        visible = h5["tracks/visible"][:]
    assert len(list(imageio.get_reader(video, format="FFMPEG").iter_data())) == frames
    out = tmp_path / "etap"
    assert gen.cli("export-etap", str(smoke_dataset), str(out)).returncode == 0
    folders = sorted(out.glob("*/sample_*"))
    assert len(folders) == 3
    first = next(f for f in folders if f.name == "sample_000000")
    gt = np.load(first / "annotations.npy", allow_pickle=True).item()
    assert gt["target_points"].shape == (tracks, frames, 2) and (gt["occluded"] == ~visible).all()
    with h5py.File(first / "data.hdf5", "r") as h5:
        assert h5["rgba"].shape[0] == frames and h5["rgba"].dtype == np.uint8
    assert gen.cli("stats", str(smoke_dataset), "--out", str(tmp_path / "stats")).returncode == 0
    pictures = {path.name for path in (tmp_path / "stats").glob("*.png")}
    assert len(pictures) == 5 and "contact_sheet.png" in pictures
