"""`eventkubric bench paper [--frames N]`: one default paper sample (512x512, 96 frames) made by gen,
end to end: wall and CPU seconds per stage, peak memory and the bytes stored.

The run is the real `eventkubric-gen --num-samples 1 --preset eventkubric --seed 4 --workers 1` in a
subprocess; per-stage seconds come from the sample's line in gen.log, peak memory from the OS (the largest
process of the run). `--frames N` runs the same stage chain in this process on the first N frames of that sample's
96-frame clip (so they move as they do in it; the camera path spans the clip) and scales the stages to
96 frames: a projection, labelled as one.
"""

from __future__ import annotations

import copy
import json
import os
import resource
import sys
import tempfile
import time
from pathlib import Path

import h5py

from eventkubric.config.settings import Config, load_config
from eventkubric.contract import h5io  # noqa: F401  (Blosc filter)
from eventkubric.contract.layout import LOG_FILE, sample_name, sample_path
from eventkubric.contract.schema import ATTR
from eventkubric.errors import InputError
from eventkubric.generate.chain import (Render, SampleKey, Scene, Simulate, Simulated, StageClock, run_chain,
                                        sample_attrs, tracks_to_pack)
from eventkubric.generate.isolated import run_tied
from eventkubric.generate.progress import read_stage_seconds
from eventkubric.generate.task import apply_worker_environment

PRESET = "eventkubric"
# The render bench's scene (18 objects). Seed 11, the first end-to-end run, starts near-black (an
# object's centre 0.43 m from the camera, likely around it): few events, flows of millions of pixels.
SEED = 4
QUICK_FRAMES = 4
PER_INTERVAL = ("upsample", "events")  # stages whose work grows with the intervals between frames
FIXED = ("scene", "simulate")  # stages run for the whole clip either way (simulate: all 96 frames)


def _usage(who: int) -> tuple[float, int]:
    """CPU seconds and peak resident bytes of this process (RUSAGE_SELF) or its finished children."""
    usage = resource.getrusage(who)
    return usage.ru_utime + usage.ru_stime, usage.ru_maxrss * 1024


def _stored(path: Path) -> dict:
    with h5py.File(path, "r") as h5:
        return {"file_bytes": path.stat().st_size, "stored_bytes": json.loads(h5.attrs[ATTR.stored_bytes]),
                "num_events": int(h5.attrs[ATTR.num_events])}


def make_sample(root: Path) -> dict:
    """One gen run of the paper preset; its wall and CPU seconds, per stage and in all, memory and bytes."""
    command = [sys.executable, "-m", "eventkubric", "gen", "--num-samples", "1", "--out", str(root),
               "--preset", PRESET, "--seed", str(SEED), "--workers", "1", "--no-progress"]
    cpu_before = _usage(resource.RUSAGE_CHILDREN)[0]
    start = time.perf_counter()
    result = run_tied(command, capture_output=True, text=True)
    wall = time.perf_counter() - start
    if result.returncode != 0:
        raise RuntimeError(f"eventkubric-gen failed: {result.stderr.strip()[-500:]}")
    cpu, peak = _usage(resource.RUSAGE_CHILDREN)
    name = sample_name(0)
    stages = read_stage_seconds(root / LOG_FILE, name)
    return {"wall_s": round(wall, 1), "cpu_s": round(cpu - cpu_before, 1), "peak_memory_bytes": peak,
            "stage_wall_s": stages["wall_s"], "stage_cpu_s": stages["cpu_s"],
            **_stored(sample_path(root, 0))}


def simulate_first_frames(cfg: Config, key: SampleKey, frames: int,
                          clock: StageClock | None = None) -> tuple[Simulated, Config]:
    """The sample's whole clip simulated, cut to its first `frames` frames (moving as they do in the whole
    clip), and a copy of `cfg` that renders that many frames."""
    simulated = run_chain([Scene(), Simulate()], key, cfg, key, clock).first_frames(frames)
    clip = copy.deepcopy(cfg)
    clip.render.num_frames = frames
    return simulated, clip


def make_clip(folder: Path, frames: int, key: SampleKey = SampleKey(SEED, 0), cfg: Config | None = None) -> dict:
    """Sample `key`'s first `frames` frames (the paper sample's by default) through the rest of the chain,
    in this process set up as a gen worker is; leaves `folder`/work.h5 and `folder`/packed.h5."""
    cores = len(os.sched_getaffinity(0))
    apply_worker_environment(cores)
    cfg = copy.deepcopy(load_config(PRESET) if cfg is None else cfg)
    cfg.dataset.seed = key.seed
    clock = StageClock()
    cpu_before, start = _usage(resource.RUSAGE_SELF)[0], time.perf_counter()
    simulated, cfg = simulate_first_frames(cfg, key, frames, clock)
    packed = folder / "packed.h5"
    with h5py.File(folder / "work.h5", "w") as h5:
        attrs = sample_attrs(key, cfg, 0, "train", json.dumps(cfg.to_dict(), sort_keys=True))
        render = Render(h5)
        run_chain([render, *tracks_to_pack(h5, packed, attrs, clock=clock, cores=cores)], simulated, cfg, key, clock)
    cpu, peak = _usage(resource.RUSAGE_SELF)
    return {"wall_s": round(time.perf_counter() - start, 1), "cpu_s": round(cpu - cpu_before, 1),
            "peak_memory_bytes": peak, "stage_wall_s": {k: round(v, 3) for k, v in clock.timings.items()},
            "stage_cpu_s": {k: round(v, 3) for k, v in clock.cpu.items()},
            "render_steady_cpu_s_per_frame": round(render.timings["steady_cpu_s_per_frame"], 3),
            **_stored(packed)}


def project(measured: dict, frames: int, full: int) -> dict:
    """Scale a `frames`-frame run to `full` frames, stage by stage: by intervals for upsample and events,
    not at all for scene and simulate, by frames for the rest."""
    def scale(stage: str) -> float:
        if stage in FIXED:
            return 1.0
        return (full - 1) / (frames - 1) if stage in PER_INTERVAL else full / frames

    out = {key: {s: round(v * scale(s), 1) for s, v in measured[key].items()}
           for key in ("stage_wall_s", "stage_cpu_s")}
    overhead_wall = measured["wall_s"] - sum(measured["stage_wall_s"].values())  # start-up, manifest
    overhead_cpu = measured["cpu_s"] - sum(measured["stage_cpu_s"].values())
    out["wall_s"] = round(sum(out["stage_wall_s"].values()) + overhead_wall, 1)
    out["cpu_s"] = round(sum(out["stage_cpu_s"].values()) + overhead_cpu, 1)
    return out


def run_benchmark(quick: bool = False, frames: int | None = None) -> dict:
    """The measured paper sample; with `frames` (or `quick`: 4 frames) a shorter one and its projection."""
    frames = QUICK_FRAMES if quick and frames is None else frames
    full = load_config(PRESET).render.num_frames
    if frames is not None and not 2 <= frames <= full:
        raise InputError(f"--frames must be in 2..{full}, got {frames}")
    result: dict = {"preset": PRESET, "seed": SEED, "cores": len(os.sched_getaffinity(0)),
                    "load_average_at_start": round(os.getloadavg()[0], 2)}
    with tempfile.TemporaryDirectory(prefix="eventkubric-bench-paper-") as tmp:
        partial = frames is not None and frames != full
        measured = make_clip(Path(tmp), frames) if partial else make_sample(Path(tmp) / "paper")
    result["load_average_at_end"] = round(os.getloadavg()[0], 2)
    result["frames"] = frames or full
    result["measured"] = measured
    if partial:
        result["projection"] = {**project(measured, frames, full),
                                "note": f"PROJECTION of the first {frames} of {full} frames (run in one process, "
                                        "not through gen) to the whole sample, not a measurement; peak memory "
                                        "and bytes are not projected"}
    return result
