"""Native (C-level) output goes where `native_output_to` points it, and only while it is active."""

import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
SCRIPT = """
import ctypes, os, sys
from eventkubric.native_output import native_output_to
libc = ctypes.CDLL(None)
print("before", flush=True)
libc.puts(b"c-buffered-before")  # C stdio, still buffered when the redirection starts
with native_output_to(sys.argv[1]):
    libc.puts(b"c-inside")
    os.write(2, b"fd2-inside\\n")
with native_output_to(None):
    libc.puts(b"c-silenced")
with native_output_to(2, fds=(1,)):
    libc.puts(b"c-to-stderr")
print("after", flush=True)
"""


def test_c_output_is_redirected_and_restored(tmp_path):
    log = tmp_path / "stages.log"
    log.write_text("earlier\n")
    run = subprocess.run([sys.executable, "-c", SCRIPT, str(log)], capture_output=True, text=True, cwd=REPO,
                         timeout=60)
    assert run.returncode == 0, run.stderr
    assert run.stdout.split() == ["before", "c-buffered-before", "after"]
    assert run.stderr.split() == ["c-to-stderr"]
    assert log.read_text().split() == ["earlier", "c-inside", "fd2-inside"]  # appended, in order
