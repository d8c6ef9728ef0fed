"""A reader that closes our stdout early (`eventkubric ... | head -1`) gets no traceback on stderr: the
CLI's own prints (--help), and every command that prints, in this process or in an isolated child."""

import os
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
TINY = ["--preset", "smoke", "--set", "render.width=16", "--set", "render.height=16", "--set",
        "render.num_frames=2", "--set", "render.samples=1", "--set", "upsample.interpolator=linear",
        "--set", "tracks.num_tracks=8"]


def closed_stdout_run(argv: list[str], cwd: Path) -> subprocess.CompletedProcess:
    read_end, write_end = os.pipe()
    os.close(read_end)  # the reader is gone before we write: every write raises BrokenPipeError
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(REPO), os.environ.get("PYTHONPATH", "")]),
               OMP_NUM_THREADS="1")
    try:
        return subprocess.run([sys.executable, "-m", "eventkubric", *argv], stdout=write_end,
                              stderr=subprocess.PIPE, text=True, timeout=300, cwd=cwd, env=env)
    finally:
        os.close(write_end)


@pytest.fixture(scope="module")
def dataset(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("closed") / "data"
    made = subprocess.run([sys.executable, "-m", "eventkubric", "gen", "--num-samples", "1", "--out", str(root),
                           "--no-progress", *TINY], capture_output=True, text=True, timeout=300,
                          env=dict(os.environ, PYTHONPATH=str(REPO), OMP_NUM_THREADS="1"))
    assert made.returncode == 0, made.stderr[-2000:]
    return root


@pytest.mark.parametrize("argv", [["--help"], ["--version"], ["install-weights"]])
def test_closed_stdout_is_quiet(argv, tmp_path):
    result = closed_stdout_run(argv, tmp_path)
    assert result.stderr == ""
    assert result.returncode == 1  # what Python's docs advise for a closed pipe


@pytest.mark.parametrize("argv", [
    ["validate", "{data}"], ["stats", "{data}", "--out", "stats"], ["export", "{data}", "evt", "--format", "evt3"],
    ["export-etap", "{data}", "etap"], ["preview", "{data}/samples/sample_000000.h5", "--out", "p.mp4"],
    ["gen", "--num-samples", "1", "--out", "{data}", "--no-progress", *TINY],
    ["render", "--out", "render", *TINY],
    ["train", "--config", "train_tiny", "--data", "synthetic:2", "--out", "run", "--set", "train.steps=2"]],
    ids=lambda argv: argv[0])
def test_every_printing_command_ends_quietly_on_a_closed_stdout(argv, dataset, tmp_path):
    result = closed_stdout_run([arg.replace("{data}", str(dataset)) for arg in argv], tmp_path)
    assert "Traceback" not in result.stderr and "BrokenPipe" not in result.stderr, result.stderr  # train: its bar
    assert result.returncode == 1
