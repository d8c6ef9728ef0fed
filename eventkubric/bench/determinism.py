"""`eventkubric bench determinism`: how much of a sample's event stream survives a change of numerics.

One preview-style scene is rendered once; its frames are upsampled (RIFE) and turned into events again
under each setting, and each pair of streams is compared record by record (x, y, t, p): the figure is the
fraction of identical events. Settings compared, side by side in one run:
- `upsample.threads` 1 vs 2: what happened before the interpolator's thread count was fixed, when it
  followed the worker's share of cores (`cores // --workers`);
- the fixed count, with the caller's torch thread count 1 vs 2 beforehand (what `--workers` now changes);
- oneDNN limited to AVX2 vs this CPU's full instruction set (a stand-in for another machine kind), in a
  child process since oneDNN reads `ONEDNN_MAX_CPU_ISA` once;
- the GPU vs the CPU, when torch sees one.
It also times the upsample stage at 1 and 2 threads: the cost of the fixed count.
"""

from __future__ import annotations

import copy
import json
import os
import sys
import tempfile
from pathlib import Path

import h5py
import numpy as np
import torch

from eventkubric.bench.upsample import render_frames
from eventkubric.config.devices import gpu_name
from eventkubric.config.loader import merge_into
from eventkubric.config.settings import Config, config_from_dict, load_config
from eventkubric.contract.schema import FRAMES
from eventkubric.events.stage import events_in_memory, simulator_from_config
from eventkubric.generate.isolated import run_tied
from eventkubric.upsample.stream import upsample_frames

THRESHOLDS = (0.2, 0.2)  # fixed contrast thresholds: only the upsampler's numerics vary


def events_of(frames: h5py.Group, cfg: Config) -> tuple[np.ndarray, float]:
    """(all events of the upsampled stream, seconds spent upsampling)."""
    simulator = simulator_from_config(cfg.events, *THRESHOLDS, rng=np.random.default_rng(0))
    events, seconds, _ = events_in_memory(upsample_frames(frames, cfg), cfg.events, simulator)
    return events, seconds


def identical_fraction(a: np.ndarray, b: np.ndarray) -> float:
    """Share of events present in both streams with the same x, y, t and p (a multiset intersection)."""
    if max(len(a), len(b)) == 0:
        return 1.0
    records = [np.ascontiguousarray(e).view(np.dtype((np.void, e.dtype.itemsize))) for e in (a, b)]
    (ua, ca), (ub, cb) = (np.unique(r, return_counts=True) for r in records)
    _, ia, ib = np.intersect1d(ua, ub, return_indices=True)
    return float(np.minimum(ca[ia], cb[ib]).sum() / max(len(a), len(b)))


def _with(cfg: Config, **upsample) -> Config:
    out = copy.deepcopy(cfg)
    merge_into(out.upsample, upsample, "upsample.")  # type-checked like --set
    out.check()
    return out


def child(path: str, config_json: str, out: str) -> None:
    """In a fresh process: the events of the file's frames and the upsampling time of a second run (the
    first loads the network)."""
    cfg = config_from_dict(json.loads(config_json))
    with h5py.File(path, "r") as h5:
        events_of(h5[FRAMES], cfg)
        events, seconds = events_of(h5[FRAMES], cfg)
    np.savez(out, events=events, seconds=seconds)


def _in_child(path: Path, cfg: Config, env: dict[str, str], out: Path) -> tuple[np.ndarray, float]:
    """`child` in a process started with `env` (as a pool worker is: passive OpenMP threads)."""
    code = "import sys; from eventkubric.bench.determinism import child; child(*sys.argv[1:])"
    env = dict(os.environ, OMP_WAIT_POLICY="PASSIVE", **env)
    run_tied([sys.executable, "-c", code, str(path), cfg.to_json(), str(out)], check=True, env=env,
             capture_output=True)
    with np.load(out) as data:
        return data["events"], float(data["seconds"])


def run_benchmark(quick: bool = False) -> dict:
    cfg = load_config("preview")
    cfg.upsample.device = "cpu"
    size, num_frames = (48, 4) if quick else (96, 8)
    result: dict = {"image_size": size, "num_frames": num_frames}
    with tempfile.TemporaryDirectory(prefix="eventkubric_bench_determinism_") as tmp:
        path, folder = Path(tmp) / "frames.h5", Path(tmp)
        render_frames(cfg, path, size, num_frames, cfg.render.fps, samples=4)
        with h5py.File(path, "r") as h5:
            frames = h5[FRAMES]
            runs = {}
            for name, threads, caller in (("fixed_after_1", 1, 1), ("fixed_after_2", 1, 2)):
                torch.set_num_threads(caller)
                runs[name] = events_of(frames, _with(cfg, threads=threads))[0]
            if gpu_name() is not None:
                runs["gpu"] = events_of(frames, _with(cfg, device="cuda"))[0]
        base = runs["fixed_after_1"]
        result["events"] = len(base)
        result["identical_caller_threads_1_vs_2_after"] = identical_fraction(base, runs["fixed_after_2"])
        one, one_s = _in_child(path, _with(cfg, threads=1), {"OMP_NUM_THREADS": "2"}, folder / "1.npz")
        two, two_s = _in_child(path, _with(cfg, threads=2), {"OMP_NUM_THREADS": "2"}, folder / "2.npz")
        avx2, _ = _in_child(path, _with(cfg, threads=1), {"ONEDNN_MAX_CPU_ISA": "AVX2"}, folder / "a.npz")
        result["identical_threads_1_vs_2_before"] = round(identical_fraction(one, two), 6)
        result["identical_child_process_vs_in_process"] = identical_fraction(base, one)
        result["identical_avx2_vs_native_isa"] = round(identical_fraction(one, avx2), 6)
        result["upsample_s_1_thread"], result["upsample_s_2_threads"] = round(one_s, 3), round(two_s, 3)
        result["upsample_cost_1_vs_2_threads"] = round(one_s / two_s, 3)
        if "gpu" in runs:
            result["gpu"] = gpu_name()
            result["identical_gpu_vs_cpu"] = round(identical_fraction(base, runs["gpu"]), 6)
    return result
