"""`eventkubric bench stress`: hunt native heap corruption (Blender + torch in one process).

Each variant runs `build_sample` (scene, physics, Cycles render, RIFE upsampling, events, tracks, pack:
exactly what one `--workers 1` gen sample does) for several seeds in ONE fresh process with glibc's heap
checks on (`MALLOC_CHECK_=3`, `MALLOC_PERTURB_`), and changes one suspect at a time:

- `baseline`        the pipeline as gen runs it
- `threads_change`  thread counts changed after the libraries initialised (1, 2, 1, ... per round)
- `torch_first`     torch and its OpenMP pool initialised before Blender is imported (the other order)
- `omp_active`      OpenMP threads spin while idle (OMP_WAIT_POLICY=ACTIVE) instead of sleeping
- `no_torch`        the linear interpolator: the network never runs (torch out of the process's work)
- `denoise`         Cycles' OIDN denoiser on (off in smoke), so OIDN and torch share the process
- `bench_size`      the `bench upsample` throughput render: 256x256, 2 frames, 4 spp, denoised

A variant's process prints one line per finished round; the driver reports the rounds done, how the
process ended (exit status or signal) and the OpenMP runtimes it had mapped.
    python -m eventkubric.bench.stress --rounds 4 --variants baseline,no_torch   (one JSON object)
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from eventkubric.generate.crash import describe_exit
from eventkubric.generate.isolated import run_tied

VARIANTS: dict[str, dict[str, str]] = {
    "baseline": {},
    "threads_change": {},
    "torch_first": {},
    "omp_active": {"OMP_WAIT_POLICY": "ACTIVE"},
    "no_torch": {},
    "denoise": {},
    "bench_size": {},
}
# Config changes of a variant (after the preset is loaded).
OVERRIDES: dict[str, dict[str, object]] = {
    "no_torch": {"upsample.interpolator": "linear"},
    "denoise": {"render.denoise": True},
    "bench_size": {"render.width": 256, "render.height": 256, "render.num_frames": 2, "render.samples": 4,
                   "render.denoise": True},
}
HEAP_CHECKS = {"MALLOC_CHECK_": "3", "MALLOC_PERTURB_": "165"}
OPENMP_LIBRARIES = ("libgomp", "libiomp", "libomp")


def openmp_runtimes() -> list[str]:
    """Paths of the OpenMP runtimes mapped into this process (two of them would be a suspect)."""
    maps = Path("/proc/self/maps").read_text().splitlines()
    return sorted({line.split()[-1] for line in maps if any(lib in line for lib in OPENMP_LIBRARIES)})


def loop(variant: str, rounds: int, preset: str) -> None:
    """The child: `rounds` samples in this one process, one line of JSON after each."""
    if variant == "torch_first":
        import torch

        torch.set_num_threads(2)
        torch.ones(64, 64) @ torch.ones(64, 64)  # start torch's OpenMP pool before Blender exists
    from eventkubric.config.loader import merge_into
    from eventkubric.config.runtime import Runtime
    from eventkubric.config.settings import load_config
    from eventkubric.generate.task import SampleJob, build_sample

    cfg = load_config(preset)
    for key, value in OVERRIDES.get(variant, {}).items():
        section, name = key.split(".")
        merge_into(getattr(cfg, section), {name: value}, f"{section}.")  # type-checked like --set
    cfg.check()
    with tempfile.TemporaryDirectory(prefix="eventkubric-stress-") as tmp:
        for k in range(rounds):
            threads = 1 + k % 2 if variant == "threads_change" else 2
            work = Path(tmp) / f"round{k}"
            work.mkdir()
            start = time.perf_counter()
            build_sample(SampleJob(tmp, k, cfg, Runtime(), "train", threads), k, 0, work)
            print(json.dumps({"round": k, "seconds": round(time.perf_counter() - start, 2),
                              "openmp": openmp_runtimes()}), flush=True)


def run_variant(variant: str, rounds: int, preset: str, timeout_s: float) -> dict:
    """One fresh process for `variant`; what it finished and how it ended."""
    env = dict(os.environ, **HEAP_CHECKS, **VARIANTS[variant])
    env.setdefault("OMP_NUM_THREADS", "2")
    command = [sys.executable, "-m", "eventkubric.bench.stress", "--child", variant, "--rounds", str(rounds),
               "--preset", preset]
    start = time.perf_counter()
    try:
        result = run_tied(command, env=env, capture_output=True, text=True, timeout=timeout_s)
        ending, stdout, stderr = describe_exit(result.returncode), result.stdout, result.stderr
    except subprocess.TimeoutExpired as exc:
        ending = "timeout"
        stdout, stderr = (exc.stdout or b"").decode(), (exc.stderr or b"").decode()
    done = [json.loads(line) for line in stdout.splitlines() if line.startswith('{"round"')]
    tail = [line for line in stderr.splitlines() if line.strip()][-1:]
    return {"rounds_done": len(done), "rounds_asked": rounds, "ended": ending,
            "wall_s": round(time.perf_counter() - start, 1),
            "openmp": done[-1]["openmp"] if done else [], "last_stderr_line": tail[0][-300:] if tail else ""}


def stress(variants: list[str], rounds: int, preset: str = "smoke", timeout_s: float = 600) -> dict:
    runs = {name: run_variant(name, rounds, preset, timeout_s) for name in variants}
    crashed = sorted(name for name, run in runs.items() if run["ended"] != describe_exit(0))
    return {"heap_checks": HEAP_CHECKS, "preset": preset, "variants": runs, "crashed": crashed}


def run_benchmark(quick: bool = False) -> dict:
    return stress(list(VARIANTS), rounds=2 if quick else 6)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m eventkubric.bench.stress", description=__doc__.split("\n")[0])
    parser.add_argument("--rounds", type=int, default=4)
    parser.add_argument("--variants", default=",".join(VARIANTS))
    parser.add_argument("--preset", default="smoke")
    parser.add_argument("--child", default=None, help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.child:
        loop(args.child, args.rounds, args.preset)
        return 0
    unknown = [v for v in args.variants.split(",") if v not in VARIANTS]
    if unknown:
        parser.error(f"unknown variants {unknown}; choose from {sorted(VARIANTS)}")
    print(json.dumps(stress(args.variants.split(","), args.rounds, args.preset), indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
