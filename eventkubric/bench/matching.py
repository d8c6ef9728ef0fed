"""`eventkubric bench matching`: the tracker's design choices, each undone alone, on the analytic check.

The check is `bench learning`'s: the default tracker (`train_tiny`) trained from scratch for 600 steps on
256 clips of a random texture under rigid motion (tracker/synthetic.RigidTextureDataset, 48x48, 8 steps)
and scored on 32 held-out clips by its mean pixel error and TAP-Vid delta_avg, beside zero motion. Each
row reverts one choice of docs/tracker.md ("Features that match") to the earlier design's, so its
difference from the first row is what that choice is worth. `quick` runs two steps per row on two clips.
"""

from __future__ import annotations

import tempfile
from dataclasses import replace
from pathlib import Path

from eventkubric.bench.learning import FULL, QUICK, train_analytic

# name -> the overrides that undo one choice (the wide encoder exists only at stride 4)
ABLATIONS = {
    "default": (),
    "wide encoder (whole-map norms, stride-8 branch)": ("model.encoder=wide", "model.feature_stride=4"),
    "dot-product correlation": ("model.correlation=dot",),
    "stride-4 features": ("model.feature_stride=4",),
    "no matching loss": ("loss.matching_weight=0",),
}


def run_benchmark(quick: bool) -> dict:
    plan = replace(QUICK, test=2) if quick else FULL
    rows = {}
    with tempfile.TemporaryDirectory(prefix="ek-bench-matching-") as work:
        for name, overrides in ABLATIONS.items():
            result = train_analytic(plan, Path(work), overrides)
            rows[name] = {"overrides": list(overrides), "mean_error_px": result["mean_error_px"],
                          "delta_avg": result["model"]["delta_avg"], "train_seconds": result["train_seconds"]}
            zero = {"mean_error_px": result["zero_motion_mean_error_px"],
                    "delta_avg": result["baselines"]["zero_motion"]["delta_avg"]}
    return {"quick": quick, "size": plan.analytic_size, "steps": plan.analytic_steps,
            "train_clips": plan.analytic_clips, "held_out_clips": plan.test, "rows": rows, "zero_motion": zero}
