"""Draw survey: the first N scenes of a preset through the scene and simulate stages (no render).

Every draw of the distribution must complete; a failure anywhere (an asset that cannot be prepared, a
physics error) is recorded with its index and message instead of stopping the survey. With a `log`
file, one JSON line per draw is appended as it finishes, so a long survey can be read while it runs.
"""

from __future__ import annotations

import collections
import json
import time
from pathlib import Path

from eventkubric.config.settings import load_config
from eventkubric.generate.chain import SampleKey, Scene, Simulate, run_chain

QUICK_DRAWS = 20


def survey(preset: str, count: int, seed: int = 0, overrides: tuple[str, ...] = (),
           log: Path | None = None, first: int = 0) -> dict:
    """Indices first..first+count-1 of `preset` (with `--set` style `overrides`) at `seed` through scene +
    simulate; failures and assets drawn."""
    cfg = load_config(preset, overrides=overrides)
    failures: dict[int, str] = {}
    drawn: collections.Counter[str] = collections.Counter()
    start = time.perf_counter()
    for index in range(first, first + count):
        key = SampleKey(seed, index)
        began = time.perf_counter()
        try:
            scene = run_chain([Scene(), Simulate()], key, cfg, key)
            drawn.update(obj.asset_id for obj in scene.spec.objects)
            error = None
        except Exception as exc:  # the survey's point: record every kind of failure and go on
            error = failures[index] = f"{type(exc).__name__}: {exc}"
        if log is not None:
            with open(log, "a") as handle:
                handle.write(json.dumps({"index": index, "seconds": round(time.perf_counter() - began, 3),
                                         "error": error}) + "\n")
    return {"preset": preset, "seed": seed, "draws": count, "failures": len(failures),
            "failed": {str(i): message for i, message in failures.items()},
            "distinct_assets": len(drawn), "objects": sum(drawn.values()),
            "seconds_per_draw": (time.perf_counter() - start) / max(count, 1)}


def run_benchmark(quick: bool, draws: int | None = None) -> dict:
    return survey("eventkubric", QUICK_DRAWS if quick or draws is None else draws)
