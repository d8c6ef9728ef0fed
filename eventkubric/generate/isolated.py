"""Run a command that renders and runs torch in one go (`eventkubric render`, `bench`) in a child process.

A native crash (a glibc heap abort, a segfault in Blender or torch, the OOM killer) would otherwise end
the command with a bare abort message and no hint of where; run in a child, it ends with one line naming
the stage the child was in and the signal (NativeCrashError, exit status 1). The child prints and exits
exactly as the command would in this process, so output and exit status are unchanged otherwise.
On Linux the child also ends when its parent does (a `kill PID` of the command, a job scheduler's
SIGKILL): it would otherwise go on rendering, orphaned, for as long as the command would have run.
`run_tied` gives the same to the subprocesses the benches start (`gen`, stress and determinism children).
"""

from __future__ import annotations

import argparse
import ctypes
import importlib
import multiprocessing as mp
import os
import signal
import subprocess
import sys
from typing import Callable

from eventkubric.errors import NativeCrashError
from eventkubric.generate import crash
from eventkubric.generate.child import prepare_child


PR_SET_PDEATHSIG = 1  # prctl(2): the signal this process gets when the thread that forked it ends


def end_with_parent(parent: int) -> None:
    """Have the kernel send SIGTERM when the parent dies (Linux; elsewhere nothing), and end now if it
    already has. The parent starts the child from its main thread, which lives as long as the command."""
    if not sys.platform.startswith("linux"):
        return
    ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGTERM)
    if os.getppid() != parent:
        os._exit(1)


def run_tied(command: list[str], **kwargs) -> subprocess.CompletedProcess:
    """`subprocess.run(command, **kwargs)` whose child ends with this process: a bench killed while its
    `gen` or stress child runs would otherwise leave that child working, orphaned."""
    parent = os.getpid()
    return subprocess.run(command, preexec_fn=lambda: end_with_parent(parent), **kwargs)


def _child(module_name: str, args: argparse.Namespace, stage_buffer, guard: Callable, parent: int) -> None:
    end_with_parent(parent)
    prepare_child()
    crash.attach(stage_buffer)
    sys.exit(guard(lambda: int(importlib.import_module(module_name).run(args) or 0)))


def run_isolated(module_name: str, args: argparse.Namespace, prog: str, guard: Callable) -> int:
    """`module.run(args)` in a spawned child under `guard` (the CLI's error-to-one-line wrapper)."""
    ctx = mp.get_context("spawn")
    stage = crash.new_stage_buffer(ctx)
    process = ctx.Process(target=_child, args=(module_name, args, stage, guard, os.getpid()))
    process.start()
    try:
        process.join()
    except KeyboardInterrupt:  # the child got the same Ctrl-C and ends itself; give it a moment
        process.join(timeout=10)
        process.kill()
        raise
    if process.exitcode >= 0:
        return process.exitcode
    raise NativeCrashError(f"{prog} crashed in stage '{crash.stage_of(stage) or 'start'}' "
                           f"({crash.describe_exit(process.exitcode)}): a native library (Blender, OIDN, "
                           "torch, h5py) ended the process; nothing was published; rerun it")
