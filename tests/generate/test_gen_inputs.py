"""Bad input to eventkubric-gen: one clear line, exit status 2, and nothing written."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from eventkubric.cli import gen_main
from eventkubric.config.settings import load_config
from eventkubric.dataset.manifest import write_manifest
from eventkubric.errors import DatasetError
from eventkubric.generate.command import check_existing

REPO = Path(__file__).resolve().parents[2]


def _refused(capsys, argv, expect):
    assert gen_main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("eventkubric: error:") and expect in err, err


def _tree(path: Path) -> dict[str, bytes]:
    return {str(p.relative_to(path)): p.read_bytes() for p in sorted(path.rglob("*")) if p.is_file()}


@pytest.mark.parametrize("n", ["0", "-3", "1000001"])
def test_non_positive_sample_count(tmp_path, capsys, n):
    _refused(capsys, ["--num-samples", n, "--out", str(tmp_path / "ds"), "--preset", "smoke"], "--num-samples")
    assert not (tmp_path / "ds").exists()


def test_unknown_preset(tmp_path, capsys):
    _refused(capsys, ["--num-samples", "2", "--out", str(tmp_path / "ds"), "--preset", "nope"], "unknown preset")
    assert not (tmp_path / "ds").exists()


def test_out_below_a_regular_file(tmp_path, capsys):
    blocker = tmp_path / "file.txt"
    blocker.write_text("x")
    _refused(capsys, ["--num-samples", "2", "--out", str(blocker / "ds"), "--preset", "smoke"], "is a file")
    assert blocker.read_text() == "x" and sorted(os.listdir(tmp_path)) == ["file.txt"]


@pytest.mark.skipif(os.geteuid() == 0, reason="root ignores folder permissions")
def test_read_only_folder(tmp_path, capsys):
    locked = tmp_path / "ro"
    locked.mkdir(mode=0o500)
    _refused(capsys, ["--num-samples", "2", "--out", str(locked / "ds"), "--preset", "smoke"], "cannot write")
    assert not any(locked.iterdir())


@pytest.mark.skipif(not Path("/sys/kernel").is_dir(), reason="needs Linux sysfs, where no file can be created")
def test_unwritable_system_folder(capsys):
    _refused(capsys, ["--num-samples", "2", "--out", "/sys/eventkubric-test", "--preset", "smoke"],
             "cannot write")
    assert not Path("/sys/eventkubric-test").exists()


def _existing(tmp_path) -> Path:
    root = tmp_path / "ds"
    root.mkdir()
    write_manifest(root, load_config("smoke"), 3)
    return root


def test_a_dataset_whose_manifest_lists_runtime_keys_in_its_config_continues(tmp_path, capsys):
    """dataset.json files written before the Config/Runtime split hold events.device and render.threads in
    their config: they are runtime settings, not another dataset."""
    root = _existing(tmp_path)
    manifest = json.loads((root / "dataset.json").read_text())
    manifest["config"]["events"]["device"] = "auto"
    manifest["config"]["render"]["threads"] = 0
    (root / "dataset.json").write_text(json.dumps(manifest))
    check_existing(root, load_config("smoke"), 3, overwrite=False)  # accepted
    changed = load_config("smoke", overrides=["render.width=32"])
    with pytest.raises(DatasetError, match="config.render.width 64 -> 32"):  # a real change still refused
        check_existing(root, changed, 3, overwrite=False)


@pytest.mark.parametrize("change, expect", [
    (["--set", "render.width=32"], "config.render.width 64 -> 32"),
    (["--seed", "5"], "config.dataset.seed 0 -> 5"),
    (["--preset", "preview"], "config.render"),
])
def test_config_mismatch_with_an_existing_dataset(tmp_path, capsys, change, expect):
    root = _existing(tmp_path)
    before = _tree(root)
    argv = ["--num-samples", "3", "--out", str(root)]
    _refused(capsys, argv + (change if "--preset" in change else ["--preset", "smoke", *change]), expect)
    assert _tree(root) == before


def test_fewer_samples_than_an_existing_dataset_has_are_refused(tmp_path, capsys):
    root = _existing(tmp_path)
    before = _tree(root)
    _refused(capsys, ["--num-samples", "2", "--out", str(root), "--preset", "smoke"],
             "is a dataset of 3 samples; --num-samples 2 would shrink it")
    assert _tree(root) == before


@pytest.mark.parametrize("overwrite", [[], ["--overwrite"]])
def test_foreign_non_empty_folder(tmp_path, capsys, overwrite):
    (tmp_path / "notes.txt").write_text("mine")
    _refused(capsys, ["--num-samples", "1", "--out", str(tmp_path), "--preset", "smoke", *overwrite],
             "not empty")
    assert sorted(os.listdir(tmp_path)) == ["notes.txt"]


@pytest.mark.parametrize("flags, expect", [(["--workers", "0"], "--workers"), (["--shard", "3/2"], "--shard"),
                                           (["--shard", "a/b"], "I/N"), (["--seed", "-1"], "--seed")])
def test_bad_parallel_options(tmp_path, capsys, flags, expect):
    _refused(capsys, ["--num-samples", "2", "--out", str(tmp_path / "ds"), "--preset", "smoke", *flags], expect)
    assert not (tmp_path / "ds").exists()


def test_ray_backend_without_ray(tmp_path, capsys, monkeypatch):
    monkeypatch.setitem(sys.modules, "ray", None)  # what an installation without the [ray] extra sees
    _refused(capsys, ["--num-samples", "2", "--out", str(tmp_path / "ds"), "--preset", "smoke", "--backend",
                      "ray"], "pip install 'eventkubric[ray]'")
    assert not (tmp_path / "ds").exists()


def test_console_entry_point_exit_status(tmp_path):
    env = dict(os.environ, PYTHONPATH=str(REPO))
    code = "from eventkubric.cli import gen_entry; gen_entry()"
    result = subprocess.run([sys.executable, "-c", code, "--num-samples", "0", "--out", str(tmp_path / "d")],
                            env=env, capture_output=True, text=True, cwd=REPO)
    assert result.returncode == 2 and "Traceback" not in result.stderr
    assert result.stderr.strip().splitlines() == ["eventkubric: error: --num-samples must be in 1..1000000, got 0"]


def test_thread_count_and_config_name_do_not_make_another_dataset():
    from eventkubric.config.settings import load_settings
    from eventkubric.dataset.manifest import identity

    a, (b, runtime) = load_config("smoke"), load_settings("smoke", overrides=["render.threads=3"])
    assert runtime.render.threads == 3
    b.name = "my_copy_of_smoke"
    assert identity(a) == identity(b)
    assert identity(a) != identity(load_config("smoke", overrides=["render.samples=8"]))


@pytest.mark.parametrize("setting, expect", [
    ("render.width=100000", "config key 'render.width': must be <= 8192"),
    ("render.height=9000", "config key 'render.height': must be <= 8192"),
    ("render.num_frames=100000", "config key 'render.num_frames': must be <= 9600"),
    ("render.samples=1000000", "config key 'render.samples': must be <= 16384"),
    ("tracks.num_tracks=10000000", "config key 'tracks.num_tracks': must be <= 65536"),
    ("scene.static_objects=[10,5000]", "config key 'scene.static_objects': must be <= 1000"),
    ("upsample.max_subframes=100000", "config key 'upsample.max_subframes': must be <= 4096"),
    ("render.width=8192", "render.width x render.height must be <= 4194304"),
])
def test_a_size_past_its_bound_is_refused_before_anything_runs(tmp_path, capsys, setting, expect):
    _refused(capsys, ["--num-samples", "1", "--out", str(tmp_path / "ds"), "--preset", "smoke", "--set", setting,
                      *(["--set", "render.height=1024"] if setting == "render.width=8192" else [])], expect)
    assert not (tmp_path / "ds").exists()


def test_the_largest_sizes_the_bounds_allow_are_accepted():
    cfg = load_config("eventkubric", overrides=["render.width=2048", "render.height=2048", "tracks.num_tracks=6990",
                                                "render.num_frames=9600"])
    assert cfg.render.width * cfg.render.height == 2048 * 2048
