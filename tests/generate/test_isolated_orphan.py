"""A command run in an isolated child (`render`, `bench`), or a subprocess a bench starts (`gen`), must
not outlive its parent: killed with SIGKILL, the parent can clean nothing up, and the child would go on
rendering for the command's length."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
PARENT = """
import argparse, sys
from eventkubric.generate.isolated import run_isolated
from tests.helpers.sleeper import unguarded
sys.exit(run_isolated("tests.helpers.sleeper", argparse.Namespace(pid_file=sys.argv[1]), "sleeper", unguarded))
"""
TIED = """
import sys
from eventkubric.generate.isolated import run_tied
code = "import argparse, sys; from tests.helpers.sleeper import run; run(argparse.Namespace(pid_file=sys.argv[1]))"
sys.exit(run_tied([sys.executable, "-c", code, sys.argv[1]]).returncode)
"""


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    with open(f"/proc/{pid}/stat") as handle:  # a zombie has ended; only its parent has not reaped it
        return handle.read().split(")")[-1].split()[0] != "Z"


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="parent-death signal is Linux's prctl")
@pytest.mark.parametrize("parent_code", [PARENT, TIED], ids=["run_isolated", "run_tied"])
def test_the_child_ends_when_its_parent_is_killed(tmp_path, parent_code):
    pid_file = tmp_path / "child.pid"
    parent = subprocess.Popen([sys.executable, "-c", parent_code, str(pid_file)], cwd=REPO)
    try:
        deadline = time.monotonic() + 60
        while not pid_file.exists() or not pid_file.read_text():
            assert time.monotonic() < deadline and parent.poll() is None, "the child never started"
            time.sleep(0.1)
        child = int(pid_file.read_text())
        assert _alive(child)
        parent.send_signal(signal.SIGKILL)
        parent.wait()
        deadline = time.monotonic() + 20
        while _alive(child) and time.monotonic() < deadline:
            time.sleep(0.1)
        assert not _alive(child), "the child outlived its killed parent"
    finally:
        parent.kill()
        if pid_file.exists() and pid_file.read_text() and _alive(int(pid_file.read_text())):
            os.kill(int(pid_file.read_text()), signal.SIGKILL)
