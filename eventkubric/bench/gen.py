"""`eventkubric bench gen`: whole-pipeline wall time per sample and per stage, 1 vs 2 workers.

Each configuration runs the real `eventkubric-gen` in a subprocess on the same seed (so both worker
counts make identical samples) and reads the per-stage timings every sample stores in its attrs. CPU time
comes from the OS accounting of the finished subprocess tree. The paper-size figure is an extrapolation
from the measured preview sample (stated in the result), not a measurement.
"""

from __future__ import annotations

import json
import os
import resource
import sys
import tempfile
import time
from pathlib import Path

import h5py

from eventkubric.config.settings import load_config
from eventkubric.contract import h5io  # noqa: F401  (Blosc filter)
from eventkubric.contract.layout import list_samples
from eventkubric.contract.schema import ATTR
from eventkubric.generate.chain import STAGES
from eventkubric.generate.isolated import run_tied

POST_RENDER = ("upsample", "events", "tracks", "pack")
PAPER_SAMPLES = 10_000


def _children_cpu_s() -> float:
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def measure(preset: str, num_samples: int, workers: int, root: Path) -> dict:
    """Generate `num_samples` with `workers` processes; wall, CPU and mean per-stage seconds per sample."""
    command = [sys.executable, "-m", "eventkubric", "gen", "--num-samples", str(num_samples), "--out",
               str(root), "--preset", preset, "--workers", str(workers), "--no-progress"]
    cpu_before, start = _children_cpu_s(), time.perf_counter()
    result = run_tied(command, capture_output=True, text=True, env=dict(os.environ, OMP_NUM_THREADS="1"))
    wall = time.perf_counter() - start
    if result.returncode != 0:
        raise RuntimeError(f"eventkubric-gen failed for {preset} x{workers}: {result.stderr.strip()[-500:]}")
    cpu = _children_cpu_s() - cpu_before
    stages = {s: 0.0 for s in STAGES}
    stored = 0
    paths = list(list_samples(root).values())
    for path in paths:
        stored += path.stat().st_size
        with h5py.File(path, "r") as h5:
            for stage, seconds in json.loads(h5.attrs[ATTR.timings]).items():
                stages[stage] += seconds / len(paths)
    total = sum(stages.values())
    return {"samples": len(paths), "wall_s": round(wall, 3), "wall_per_sample_s": round(wall / len(paths), 3),
            "cpu_s_per_sample": round(cpu / len(paths), 3),
            "stage_s": {k: round(v, 4) for k, v in stages.items()},
            "stage_share": {k: round(v / total, 4) for k, v in stages.items()},
            "stored_mb_per_sample": round(stored / len(paths) / 1e6, 3)}


def paper_estimate(preview: dict, cores: int) -> dict:
    """Scale the measured 1-worker preview sample to the paper preset, stage by stage:
    render by pixels x frames x samples per pixel (an upper bound: Cycles grows sub-linearly in spp),
    upsample and events also by the image width (motion in pixels, so sub-frames per interval, grows with
    it, until upsample.max_subframes caps it), scene/simulate not at all, tracks and pack by pixels x frames.

    Two figures: core-hours reserved (wall seconds x the cores one worker held, what a cluster bills) and
    CPU-hours used (the OS's CPU time of the measured run, process start-up included, scaled the same way).
    """
    small, paper = load_config("preview"), load_config("eventkubric")
    pixels_frames = (paper.render.width * paper.render.height * paper.render.num_frames) / (
        small.render.width * small.render.height * small.render.num_frames)
    motion = paper.render.width / small.render.width
    spp = paper.render.samples / small.render.samples
    scale = {"scene": 1.0, "simulate": 1.0, "render": pixels_frames * spp,
             "upsample": pixels_frames * motion, "events": pixels_frames * motion,
             "tracks": pixels_frames, "pack": pixels_frames}
    stages = preview["stage_s"]
    scaled = {k: stages[k] * scale[k] for k in stages}
    wall = sum(scaled.values())
    cpu_ratio = preview["cpu_s_per_sample"] / max(sum(stages.values()), 1e-9)
    return {"wall_s_per_sample_1_worker": round(wall, 1),
            "stage_s": {k: round(v, 1) for k, v in scaled.items()},
            "core_hours_reserved_for_10000": round(wall * cores * PAPER_SAMPLES / 3600),
            "cpu_hours_used_for_10000": round(wall * cpu_ratio * PAPER_SAMPLES / 3600),
            "scale": {k: round(v, 1) for k, v in scale.items()},
            "model": "measured 1-worker preview stages scaled to 512x512x96 at 64 spp (render linear in "
                     f"pixel-samples: an upper bound); {cores} cores per worker"}


def run_benchmark(quick: bool) -> dict:
    plan = {"smoke": 2} if quick else {"smoke": 4, "preview": 2}
    result: dict = {"cores": len(os.sched_getaffinity(0)), "quick": quick,
                    "load_average_at_start": round(os.getloadavg()[0], 2)}
    with tempfile.TemporaryDirectory(prefix="eventkubric-bench-") as tmp:
        for preset, count in plan.items():
            runs = {w: measure(preset, count, w, Path(tmp) / f"{preset}-{w}") for w in (1, 2)}
            stages = runs[1]["stage_s"]
            result[preset] = {"workers_1": runs[1], "workers_2": runs[2],
                              "speedup_2_vs_1": round(runs[1]["wall_s"] / runs[2]["wall_s"], 3),
                              "post_render_over_render": round(
                                  sum(stages[s] for s in POST_RENDER) / max(stages["render"], 1e-9), 4)}
    result["load_average_at_end"] = round(os.getloadavg()[0], 2)  # a shared machine makes figures noisy
    if "preview" in result:
        result["post_render_target_met"] = result["preview"]["post_render_over_render"] < 0.25
        result["paper_estimate"] = paper_estimate(result["preview"]["workers_1"], result["cores"])
    return result
