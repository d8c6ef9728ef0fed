"""Stage benchmarks: `eventkubric bench STAGE [--json]`.

Each stage's benchmark lives beside the stage (`<package>/bench.py`) and returns a JSON-able dict. Speed
targets are reported as ratios measured side by side in the same run, since these machines are shared.
"""

from __future__ import annotations

import argparse
import importlib
import json

from eventkubric import crash

STAGES = {
    "scene": "eventkubric.scene.bench",
    "render": "eventkubric.render.bench",
    "upsample": "eventkubric.upsample.bench",
    "fidelity": "eventkubric.upsample.fidelity_bench",
    "events": "eventkubric.events.bench",
    "tracks": "eventkubric.tracks.bench",
    "gen": "eventkubric.pipeline_bench",
    "determinism": "eventkubric.determinism_bench",
    "loader": "eventkubric.data.bench",
    "tracker": "eventkubric.tracker.bench",
    "stress": "eventkubric.stress",
}


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("stage", choices=sorted(STAGES))
    parser.add_argument("--json", action="store_true", help="print one JSON object instead of a summary")
    parser.add_argument("--quick", action="store_true", help="smaller sizes, for a fast sanity run")
    parser.add_argument("--out", default=None, help="also write the JSON result to this file")


def run(args: argparse.Namespace) -> int:
    crash.mark_stage(f"bench {args.stage}")
    module = importlib.import_module(STAGES[args.stage])
    result = module.run_benchmark(quick=args.quick)
    text = json.dumps(result, indent=2, sort_keys=True)
    if args.out:
        with open(args.out, "w") as handle:
            handle.write(text + "\n")
    if args.json:
        print(text)
    else:
        for key, value in sorted(result.items()):
            print(f"{key}: {value}")
    return 0
