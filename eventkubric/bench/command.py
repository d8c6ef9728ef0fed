"""Stage benchmarks: `eventkubric bench STAGE [--json]`.

Each stage's benchmark lives beside the stage (`<package>/bench.py`) and returns a JSON-able dict. Speed
targets are reported as ratios measured side by side in the same run, since these machines are shared.
"""

from __future__ import annotations

import argparse
import importlib
import json
from pathlib import Path

from eventkubric.bench.fidelity_cases import SCENES, VARIANTS
from eventkubric.config.devices import DEVICES
from eventkubric.errors import InputError
from eventkubric.generate import crash

STAGES = {
    "scene": "eventkubric.bench.scene",
    "draws": "eventkubric.bench.draws",
    "render": "eventkubric.bench.render",
    "upsample": "eventkubric.bench.upsample",
    "fidelity": "eventkubric.bench.fidelity",
    "motion": "eventkubric.bench.motion",
    "steps": "eventkubric.bench.steps",
    "events": "eventkubric.bench.events",
    "tracks": "eventkubric.bench.tracks",
    "gen": "eventkubric.bench.gen",
    "determinism": "eventkubric.bench.determinism",
    "loader": "eventkubric.bench.loader",
    "tracker": "eventkubric.bench.tracker",
    "learning": "eventkubric.bench.learning",
    "matching": "eventkubric.bench.matching",
    "stress": "eventkubric.bench.stress",
    "gpu": "eventkubric.bench.gpu.checks",
    "paper": "eventkubric.bench.paper",
    "storage": "eventkubric.bench.storage",
    "sensor": "eventkubric.bench.sensor",
}
DRAWS_MODULE = "eventkubric.bench.paper_draws"  # `bench paper --samples N`
GPU_OPTIONS = ("device", "keyframes", "make_keyframes", "only")
FIDELITY_OPTIONS = ("size", "scenes", "variants")


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("stage", choices=sorted(STAGES))
    parser.add_argument("--json", action="store_true", help="print one JSON object instead of a summary")
    parser.add_argument("--quick", action="store_true", help="smaller sizes, for a fast sanity run")
    parser.add_argument("--out", default=None, help="also write the JSON result to this file (and, for a "
                        "stage that plots, the figure beside it as .png)")
    parser.add_argument("--frames", type=int, default=None, metavar="N",
                        help="bench paper only: a clip of N frames, projected to the full sample")
    parser.add_argument("--draws", type=int, default=None, metavar="N",
                        help="bench draws only: survey the first N scenes of the paper preset (default 20)")
    parser.add_argument("--samples", type=int, default=None, metavar="N",
                        help="bench paper only: the first N of its listed draws of the preset, each on its "
                             "first --frames frames (default 2) against a 256-sample render (docs/pipeline.md)")
    parser.add_argument("--sizes", type=int, nargs="+", default=None, metavar="N",
                        help="bench learning only: the training-set sizes, increasing (default 8 32 128 512)")
    fidelity = parser.add_argument_group("bench fidelity only (docs/upsample.md, \"Event fidelity\")")
    fidelity.add_argument("--size", type=int, default=None, metavar="PX",
                          help="render the scenes at PX x PX (default 64) with the samples per pixel that keep "
                               "the default's samples per frame (128: 64 spp)")
    fidelity.add_argument("--scenes", nargs="+", choices=[name for name, _, _ in SCENES],
                          help="score only these scenes")
    fidelity.add_argument("--variants", nargs="+", choices=list(VARIANTS), help="score only these variants")
    parser.add_argument("--real", metavar="FILE", default=None,
                        help="bench sensor only: the real recording (any format `eventkubric import` reads, or "
                             "an imported sample) whose statistics the presets are set beside")
    gpu = parser.add_argument_group("bench gpu only (docs/gpu.md)")
    gpu.add_argument("--device", choices=DEVICES, default=None,
                     help="device under test (default auto: every check skipped without a GPU); "
                          "cpu: the dry run, tiny sizes with the CPU standing in for the GPU")
    gpu.add_argument("--keyframes", metavar="FILE", help="rendered keyframes for the sample check")
    gpu.add_argument("--make-keyframes", metavar="FILE",
                     help="render the keyframes file (needs bpy; --quick: smoke preset) and exit")
    gpu.add_argument("--only", nargs="+", metavar="CHECK", help="run only these checks")


def _run_stage(module, args: argparse.Namespace) -> tuple[dict, int]:
    """The stage's result and exit status; only `bench gpu` takes the GPU options and can fail."""
    given = [f"--{name.replace('_', '-')}" for name in GPU_OPTIONS if getattr(args, name) is not None]
    if given and args.stage != "gpu":
        raise InputError(f"{', '.join(given)} apply to 'eventkubric bench gpu' only")
    for name in ("frames", "samples"):
        if getattr(args, name) is not None and args.stage != "paper":
            raise InputError(f"--{name} applies to 'eventkubric bench paper' only")
    if (args.real is not None) != (args.stage == "sensor"):
        raise InputError("'eventkubric bench sensor' needs --real FILE, and --real applies to it only")
    if args.sizes is not None and args.stage != "learning":
        raise InputError("--sizes applies to 'eventkubric bench learning' only")
    if args.stage == "learning":
        return module.run_benchmark(quick=args.quick, sizes=args.sizes, out=args.out), 0
    if args.draws is not None and args.stage != "draws":
        raise InputError("--draws applies to 'eventkubric bench draws' only")
    given = [f"--{name}" for name in FIDELITY_OPTIONS if getattr(args, name) is not None]
    if given and args.stage != "fidelity":
        raise InputError(f"{', '.join(given)} apply to 'eventkubric bench fidelity' only")
    if given and args.quick:
        raise InputError(f"{', '.join(given)} and --quick exclude each other: --quick has its own size and scene")
    if args.stage == "fidelity":
        return module.run_benchmark(quick=args.quick, size=args.size, scenes=args.scenes,
                                    variants=args.variants), 0
    if args.stage == "paper" and args.samples is not None:
        return importlib.import_module(DRAWS_MODULE).run_benchmark(args.samples, args.frames, args.quick), 0
    if args.stage == "paper":
        return module.run_benchmark(quick=args.quick, frames=args.frames), 0
    if args.stage == "sensor":
        return module.run_benchmark(args.real, quick=args.quick), 0
    if args.stage == "draws":
        return module.run_benchmark(quick=args.quick, draws=args.draws), 0
    if args.stage != "gpu":
        return module.run_benchmark(quick=args.quick), 0
    if args.make_keyframes:
        return module.make_keyframes(args.make_keyframes, quick=args.quick), 0
    result = module.run_benchmark(args.device or "auto", args.keyframes, args.only)
    return result, module.exit_status(result)


def run(args: argparse.Namespace) -> int:
    crash.mark_stage(f"bench {args.stage}")
    module = importlib.import_module(STAGES[args.stage])
    result, status = _run_stage(module, args)
    text = json.dumps(result, indent=2, sort_keys=True)
    if args.out:
        with open(args.out, "w") as handle:
            handle.write(text + "\n")
        if hasattr(module, "write_figure"):
            module.write_figure(result, Path(args.out).with_suffix(".png"))
    if args.json:
        print(text)
    else:
        for key, value in sorted(result.items()):
            print(f"{key}: {value}")
    return status
