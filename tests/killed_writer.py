"""A real leftover of a writer killed mid-write: a child process opens `atomic_path(target)` (or makes its
partial folder), writes into it and SIGKILLs itself, as `kill -9` would stop eventkubric mid-write."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
CHILD = """
import os, signal, sys
from pathlib import Path
from eventkubric.atomic import atomic_path, partial_path
target = Path(sys.argv[1])
if sys.argv[2] == "folder":
    partial_path(target).mkdir(parents=True)
    (partial_path(target) / "half.npz").write_bytes(b"half")
    print(partial_path(target), flush=True)
    os.kill(os.getpid(), signal.SIGKILL)
with atomic_path(target) as tmp:
    tmp.write_bytes(b"half")
    print(tmp, flush=True)
    os.kill(os.getpid(), signal.SIGKILL)
"""


def killed_write(target: Path, kind: str = "file") -> Path:
    """The partial file (or folder, kind='folder') a killed writer of `target` left; it exists."""
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(REPO), os.environ.get("PYTHONPATH", "")]))
    result = subprocess.run([sys.executable, "-c", CHILD, str(target), kind], capture_output=True, text=True,
                            env=env)
    assert result.returncode == -9, result.stderr
    leftover = Path(result.stdout.strip())
    assert leftover.exists() and leftover.parent == target.parent
    return leftover
