"""`bench determinism --quick`: the pinned interpolator gives identical events whatever the caller's torch
thread count, and a fresh process gives the same events as the bench's own."""

import json
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]


def test_quick_determinism_bench_reports_identical_events():
    run = subprocess.run([sys.executable, "-m", "eventkubric", "bench", "determinism", "--quick", "--json"],
                         capture_output=True, text=True, cwd=REPO, timeout=600)
    assert run.returncode == 0, run.stderr[-2000:]
    report = json.loads(run.stdout)
    assert report["events"] > 1000
    assert report["identical_caller_threads_1_vs_2_after"] == 1.0
    assert report["identical_child_process_vs_in_process"] == 1.0
