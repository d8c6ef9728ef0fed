"""Write-then-rename, so no reader ever sees a half-written file under its final name (even after kill -9).

The temporary name is `.NAME.HOST-PID.partial` beside the target: hidden, never matched by the readers'
globs (`sample_*.h5`, `*.txt`), and naming its writer, so a later run can remove exactly what dead writers
left (`remove_stale_partials`) without touching a live writer's file: another shard or a Ray worker may
be writing into the same folder, possibly from another host sharing it.
"""

from __future__ import annotations

import contextlib
import os
import re
import shutil
import socket
from collections.abc import Iterator
from pathlib import Path

PARTIAL_SUFFIX = ".partial"
HOST = re.sub(r"[^A-Za-z0-9]+", "_", socket.gethostname()) or "host"
WRITER = re.compile(r"\.(?P<host>[A-Za-z0-9_]+)-(?P<pid>\d+)" + re.escape(PARTIAL_SUFFIX) + "$")


def partial_path(target: str | Path) -> Path:
    """The temporary name this process uses for `target` (a file or a folder)."""
    target = Path(target)
    return target.with_name(f".{target.name}.{HOST}-{os.getpid()}{PARTIAL_SUFFIX}")


@contextlib.contextmanager
def atomic_path(target: str | Path) -> Iterator[Path]:
    """A temporary path beside `target`, fsynced and renamed onto it only if the block succeeds.

    On any error the temporary file is removed and `target` is left as it was.
    """
    target = Path(target)
    target.parent.mkdir(parents=True, exist_ok=True)
    tmp = partial_path(target)
    try:
        yield tmp
        with open(tmp, "rb") as handle:
            os.fsync(handle.fileno())
        os.replace(tmp, target)
    finally:
        tmp.unlink(missing_ok=True)


def _alive(pid: int) -> bool:
    """Whether process `pid` of this host still runs (a zombie, killed but not yet reaped, does not)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except (OSError, IndexError):
        return True


def remove_stale_partials(folder: str | Path) -> list[Path]:
    """Remove the temporary files and folders in `folder` whose writer on this host has died."""
    removed = []
    for path in Path(folder).glob(f".*{PARTIAL_SUFFIX}"):
        writer = WRITER.search(path.name)
        if writer is None or writer["host"] != HOST or _alive(int(writer["pid"])):
            continue
        shutil.rmtree(path, ignore_errors=True) if path.is_dir() else path.unlink(missing_ok=True)
        removed.append(path)
    return removed
