"""A reader that closes our stdout early (`eventkubric ... | head -1`) gets no traceback on stderr: the
CLI's own prints (--help) and a command's (install-weights, its weights already there) alike."""

import os
import subprocess
import sys

import pytest


@pytest.mark.parametrize("argv", [["--help"], ["--version"], ["install-weights"]])
def test_closed_stdout_is_quiet(argv):
    read_end, write_end = os.pipe()
    os.close(read_end)  # the reader is gone before we write: every write raises BrokenPipeError
    try:
        result = subprocess.run([sys.executable, "-m", "eventkubric", *argv], stdout=write_end,
                                stderr=subprocess.PIPE, text=True, timeout=120)
    finally:
        os.close(write_end)
    assert result.stderr == ""
    assert result.returncode == 1  # what Python's docs advise for a closed pipe
