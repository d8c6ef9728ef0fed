"""Command-line entry points: `eventkubric <command>` and `eventkubric-gen`.

Each command lives in the module that owns it, which exposes `configure(parser)` and `run(args) -> int`.
Only the chosen command's module is imported, so e.g. `validate` never loads Blender and runs on the core
install; a command that needs the `[gen]` extra says so in one line where the extra is missing.
"""

from __future__ import annotations

import argparse
import importlib
import importlib.util
import os
import sys

from eventkubric.errors import EventKubricError

COMMANDS: dict[str, tuple[str, str]] = {
    "gen": ("eventkubric.generate.command", "generate a dataset (same as eventkubric-gen)"),
    "render": ("eventkubric.generate.render_command", "one scene through scene/simulate/render only"),
    "validate": ("eventkubric.generate.validate_command", "check every sample of a dataset against the contract"),
    "preview": ("eventkubric.dataset.preview", "video/GIF of events with tracks overlaid"),
    "stats": ("eventkubric.dataset.stats", "dataset statistics, printed and plotted"),
    "export-etap": ("eventkubric.dataset.etap_export", "write the layout the public ETAP code reads"),
    "export": ("eventkubric.dataset.export_formats", "events as EVT 3.0 or DSEC h5, for other tools"),
    "import": ("eventkubric.dataset.import_recording", "a real event recording as an events-only sample"),
    "bench": ("eventkubric.bench.command", "stage benchmarks"),
    "train": ("eventkubric.tracker.train_command", "train the ETAP-style tracker"),
    "evaluate": ("eventkubric.tracker.evaluate_command", "evaluate a tracker checkpoint"),
    "track": ("eventkubric.tracker.track_command", "run a tracker checkpoint on one sample, e.g. a real recording"),
    "prepare-assets": ("eventkubric.scene.warm_cache", "prepare every asset of the configured sources"),
    "check-assets": ("eventkubric.scene.asset_check", "check every bundled mesh; print the catalog's drops"),
    "install-weights": ("eventkubric.upsample.weights", "fetch and verify the RIFE weights"),
}
# Commands that render and run torch in one process: run in a child, so a native crash names its stage.
ISOLATED = {"render", "bench"}
# What the `[gen]` extra (pyproject.toml) installs, absent from a core install. The commands in
# GEN_COMMANDS look for it before they start (gen's samples run in child processes, whose import errors
# would only count as failed samples); any other command that meets one of its modules missing says the
# same. bmesh, mathutils and bpy_extras come with bpy (importable once bpy is).
GEN_EXTRA_MODULES = ("bpy", "pybullet", "trimesh", "scipy", "OpenEXR", "cv2", "PIL", "imageio", "matplotlib")
GEN_EXTRA_IMPORTS = {*GEN_EXTRA_MODULES, "bmesh", "mathutils", "bpy_extras", "pybullet_data", "pybullet_utils",
                     "imageio_ffmpeg"}
GEN_COMMANDS = {"gen", "render", "preview", "stats", "prepare-assets", "check-assets"}


class GenExtraMissing(EventKubricError):
    """A command needs a package of the `[gen]` extra that is not installed."""

    def __init__(self, module: str):
        super().__init__(f"this command needs the generation extra (no module '{module}'): "
                         "pip install 'eventkubric[gen]'")


def require_gen_extra() -> None:
    missing = [name for name in GEN_EXTRA_MODULES if importlib.util.find_spec(name) is None]
    if missing:
        raise GenExtraMissing(missing[0])


def _run_command(module_name: str, prog: str, argv: list[str], isolated: bool = False) -> int:
    module = importlib.import_module(module_name)
    summary = " ".join((module.__doc__ or "").strip().split("\n\n")[0].split())
    parser = argparse.ArgumentParser(prog=prog, description=summary)
    module.configure(parser)
    args = parser.parse_args(argv)
    if isolated:
        from eventkubric.generate.isolated import run_isolated

        return run_isolated(module_name, args, prog, _guarded)
    return int(module.run(args) or 0)


def _guarded(call) -> int:
    """Turn the project's own errors, and a missing `[gen]` extra, into one line on stderr and exit status 2
    (1 for a native crash)."""
    try:
        return call()
    except ModuleNotFoundError as exc:
        if (exc.name or "").split(".")[0] not in GEN_EXTRA_IMPORTS:
            raise
        return _report(GenExtraMissing(exc.name))
    except EventKubricError as exc:
        return _report(exc)
    except KeyboardInterrupt:
        print("eventkubric: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        _drop_stdout()
        return 1


def _drop_stdout() -> None:
    """The reader of our stdout has gone (`| head`): send what is left to /dev/null, so that neither this
    nor the interpreter's last flush prints a traceback."""
    os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())


def _exit(command) -> None:
    """Exit with `command()`'s status, or 1 if the reader of stdout went away (as Python's docs advise)."""
    try:
        status = command()
        sys.stdout.flush()
    except BrokenPipeError:
        _drop_stdout()
        status = 1
    sys.exit(status)


def _report(exc: EventKubricError) -> int:
    print(f"eventkubric: error: {exc}", file=sys.stderr)
    return exc.exit_status


def _run_named(name: str, prog: str, argv: list[str]) -> int:
    if name in GEN_COMMANDS:
        require_gen_extra()
    module_name, _ = COMMANDS[name]
    return _run_command(module_name, prog, argv, name in ISOLATED)


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or argv[0] in ("-h", "--help"):
        print("usage: eventkubric COMMAND [options]\n\ncommands:")
        for name, (_, summary) in COMMANDS.items():
            print(f"  {name:<16} {summary}")
        return 0 if argv else 2
    if argv[0] == "--version":
        from eventkubric import __version__
        print(__version__)
        return 0
    name = argv[0]
    if name not in COMMANDS:
        print(f"eventkubric: error: unknown command '{name}'; run 'eventkubric --help' for the list",
              file=sys.stderr)
        return 2
    return _guarded(lambda: _run_named(name, f"eventkubric {name}", argv[1:]))


def gen_main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    return _guarded(lambda: _run_named("gen", "eventkubric-gen", argv))


def entry() -> None:
    _exit(main)


def gen_entry() -> None:
    _exit(gen_main)
