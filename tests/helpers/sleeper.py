"""A command for run_isolated that writes its pid to `args.pid_file` and then waits (tests only)."""

import os
import time
from pathlib import Path


def run(args) -> int:
    Path(args.pid_file).write_text(str(os.getpid()))
    time.sleep(120)
    return 0


def unguarded(command):
    """run_isolated's guard without the CLI's error handling."""
    return command()
