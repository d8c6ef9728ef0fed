"""Generate an EventKubric dataset: every sample through scene, physics, render, upsampling, events,
tracks and packing; resumable, parallel (local processes or Ray) and shardable.

    eventkubric-gen --num-samples N --out DIR [--preset NAME | --config FILE] [--seed S] [--workers W]
                    [--backend local|ray] [--ray-address ADDR] [--shard I/N] [--overwrite] [--set k=v ...]

Rerunning the same command completes only what is missing. Exit status: 0 when every sample of this run
(or shard) exists, 1 when some failed after their retries (listed in DIR/dataset.json), 2 for bad input.
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import shutil
import tempfile
from dataclasses import dataclass
from pathlib import Path

from eventkubric.atomic import remove_stale_partials
from eventkubric.config.runtime import Runtime, split_runtime
from eventkubric.config.settings import Config, add_config_arguments, settings_from_args
from eventkubric.contract.layout import (DAMAGED_DIR, FAILED_DIR, LOG_FILE, MANIFEST, MAX_SAMPLES, PROGRESS_FILE,
                                         SAMPLES_DIR, SPLITS_DIR, STAGE_LOG, WORK_DIR, list_samples, sample_name,
                                         sample_path)
from eventkubric.dataset.manifest import identity, read_manifest, split_of, write_manifest
from eventkubric.errors import ConfigError, DatasetError, EventKubricError
from eventkubric.generate.backends import import_ray, run_pool, run_ray
from eventkubric.generate.progress import read_status
from eventkubric.generate.task import SampleJob, SampleOutcome

OWN_ENTRIES = (SAMPLES_DIR, WORK_DIR, FAILED_DIR, DAMAGED_DIR, SPLITS_DIR, MANIFEST, LOG_FILE, STAGE_LOG)
log = logging.getLogger("eventkubric.gen")


@dataclass
class Plan:
    """A checked request: nothing has been written when one exists."""

    root: Path
    cfg: Config
    runtime: Runtime
    num_samples: int
    indices: list[int]
    workers: int
    threads: int
    backend: str
    ray_address: str | None
    overwrite: bool
    progress: bool


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--num-samples", type=int, required=True, metavar="N")
    parser.add_argument("--out", required=True, metavar="DIR", help="dataset folder (created if missing)")
    parser.add_argument("--seed", type=int, default=None, help="dataset seed (default: dataset.seed)")
    parser.add_argument("--workers", type=int, default=1, help="samples generated at once (processes)")
    parser.add_argument("--backend", choices=("local", "ray"), default="local")
    parser.add_argument("--ray-address", default=None, help="Ray cluster address (default: start a local Ray)")
    parser.add_argument("--shard", default=None, metavar="I/N",
                        help="generate only indices i with i %% N == I (e.g. a SLURM array task)")
    parser.add_argument("--overwrite", action="store_true",
                        help="discard an existing dataset in DIR (needed when its config differs)")
    parser.add_argument("--no-progress", dest="progress", action="store_false", help="no progress bar")
    add_config_arguments(parser)


def parse_shard(text: str | None, num_samples: int) -> list[int]:
    if text is None:
        return list(range(num_samples))
    try:
        shard, count = (int(part) for part in text.split("/"))
    except ValueError:
        raise DatasetError(f"--shard '{text}' is not of the form I/N (e.g. 0/4)") from None
    if count < 1 or not 0 <= shard < count:
        raise DatasetError(f"--shard {text}: need N >= 1 and 0 <= I < N")
    return list(range(shard, num_samples, count))


def check_writable(root: Path) -> None:
    """Probe the folder (or its nearest existing parent) with a temporary file; nothing is left behind."""
    probe = root
    while not probe.exists():
        probe = probe.parent
    if not probe.is_dir():
        raise DatasetError(f"cannot create '{root}': '{probe}' is a file, not a folder; choose another --out")
    try:
        handle, name = tempfile.mkstemp(dir=probe, prefix=".eventkubric-probe-")
        os.close(handle)
        os.unlink(name)
    except OSError as exc:
        raise DatasetError(f"cannot write to '{probe}' ({exc.strerror}); choose a writable --out") from None


def _differences(old: dict, new: dict, prefix: str = "") -> list[str]:
    out = []
    for key in sorted(set(old) | set(new)):
        a, b = old.get(key), new.get(key)
        if isinstance(a, dict) and isinstance(b, dict):
            out += _differences(a, b, f"{prefix}{key}.")
        elif a != b:
            out.append(f"{prefix}{key} {json.dumps(a)} -> {json.dumps(b)}")
    return out


def with_added_keys(stored: dict, defaults: dict) -> dict:
    """`stored` with every key it lacks taken from `defaults`: a config key added since the dataset was made
    has a default that reproduces what came before it, so the dataset is still the same one."""
    out = dict(stored)
    for key, value in defaults.items():
        if key not in out:
            out[key] = value
        elif isinstance(out[key], dict) and isinstance(value, dict):
            out[key] = with_added_keys(out[key], value)
    return out


def check_existing(root: Path, cfg: Config, num_samples: int, overwrite: bool) -> None:
    """Refuse a folder holding something else, a dataset made with different settings, or fewer samples
    than the dataset has: a dataset grows (more samples make only the new ones) but never shrinks."""
    if not root.exists():
        return
    if not (root / MANIFEST).exists():
        if any(root.iterdir()):
            raise DatasetError(f"'{root}' is not empty and holds no {MANIFEST}; choose an empty or new --out")
        return
    if overwrite:
        return
    manifest = read_manifest(root)
    wanted = json.loads(json.dumps(identity(cfg)))
    stored = {key: manifest.get(key) for key in wanted}
    if isinstance(stored["config"], dict):  # a manifest from before the Runtime split lists its keys too
        stored["config"] = split_runtime(stored["config"])[0]
        stored["config"] = with_added_keys(stored["config"], json.loads(json.dumps(identity(Config())["config"])))
    diff = _differences(stored, wanted)
    if diff:
        raise DatasetError(f"'{root}' was made with different settings ({'; '.join(diff[:3])}"
                           f"{'; ...' if len(diff) > 3 else ''}); rerun with the same ones, "
                           "choose another --out, or pass --overwrite to discard it")
    recorded = int(manifest.get("num_samples", 0))
    if num_samples < recorded:
        raise DatasetError(f"'{root}' is a dataset of {recorded} samples; --num-samples {num_samples} would "
                           f"shrink it, which gen never does: ask for {recorded} or more to grow it, or pass "
                           "--overwrite to discard it")


def make_plan(args: argparse.Namespace) -> Plan:
    if not 0 < args.num_samples <= MAX_SAMPLES:
        raise DatasetError(f"--num-samples must be in 1..{MAX_SAMPLES}, got {args.num_samples}")
    if args.workers <= 0:
        raise DatasetError(f"--workers must be >= 1, got {args.workers}")
    cfg, runtime = settings_from_args(args)
    if args.seed is not None:
        if args.seed < 0:
            raise ConfigError(f"--seed must be >= 0, got {args.seed}")
        cfg.dataset.seed = args.seed
    indices = parse_shard(args.shard, args.num_samples)
    if args.backend == "ray":
        import_ray()
    root = Path(args.out)
    check_writable(root)
    check_existing(root, cfg, args.num_samples, args.overwrite)
    cores = len(os.sched_getaffinity(0))
    threads = runtime.render.threads or max(1, cores // args.workers)
    return Plan(root, cfg, runtime, args.num_samples, indices, args.workers, threads, args.backend, args.ray_address,
                args.overwrite, args.progress)


def prepare_folder(plan: Plan) -> None:
    """Create the layout (discarding an old dataset on --overwrite), drop temporary leftovers of a killed
    run and record the settings at once, so a rerun can tell whether it continues the same dataset."""
    root = plan.root
    if plan.overwrite and root.exists():
        for name in OWN_ENTRIES:
            path = root / name
            shutil.rmtree(path) if path.is_dir() else path.unlink(missing_ok=True)
    for name in (SAMPLES_DIR, WORK_DIR, SPLITS_DIR):
        (root / name).mkdir(parents=True, exist_ok=True)
    for folder in (root, root / SPLITS_DIR, root / FAILED_DIR):
        remove_stale_partials(folder)
    write_manifest(root, plan.cfg, plan.num_samples, status="running")


def start_log(root: Path) -> logging.Handler:
    handler = logging.FileHandler(root / LOG_FILE)
    handler.setFormatter(logging.Formatter("%(asctime)s %(levelname)s %(message)s"))
    log.addHandler(handler)
    log.setLevel(logging.INFO)
    log.propagate = False
    return handler


class Progress:
    """Counts outcomes, logs them and drives the tqdm bar (done, rate, time left), which also shows where
    the samples in work are (stage, frame k/T, time left in the stage) from their workers' status files."""

    def __init__(self, plan: Plan, already: int):
        from tqdm import tqdm

        self.bar = tqdm(total=len(plan.indices), initial=already, unit="sample", disable=not plan.progress,
                        dynamic_ncols=True, desc="eventkubric-gen")
        self.counts = {"done": 0, "exists": 0, "failed": 0}
        self.work = plan.root / WORK_DIR

    def refresh(self) -> None:
        """Show the in-flight samples' stages (the first two) after the bar."""
        if self.bar.disable:
            return
        statuses = [s for s in map(read_status, sorted(self.work.glob(f"*/{PROGRESS_FILE}"))) if s is not None]
        where = "; ".join(status.describe() for status in statuses[:2])
        self.bar.set_postfix_str(f"{where} failed={self.counts['failed']}")

    def __call__(self, outcome: SampleOutcome) -> None:
        name = sample_name(outcome.index)
        if outcome.status == "fatal":
            log.error("%s: %s", name, outcome.errors[0])
            raise EventKubricError(f"{name}: {outcome.errors[0]}")
        self.counts[outcome.status] += 1
        for error in outcome.errors:
            log.warning("%s: %s", name, error)
        if outcome.status == "failed":
            log.error("%s: failed after %d attempts", name, outcome.attempts)
        else:
            stages = " ".join(f"{k}={v:.2f}s" for k, v in outcome.timings.items())
            log.info("%s: %s in %.2fs (%d attempts) %s", name, outcome.status, outcome.seconds,
                     outcome.attempts, stages)
        self.bar.update(1)
        self.refresh()


def run(args: argparse.Namespace) -> int:
    plan = make_plan(args)
    prepare_folder(plan)
    handler = start_log(plan.root)
    try:
        return generate(plan)
    finally:
        log.removeHandler(handler)
        handler.close()


def finish_manifest(root: Path, cfg: Config, num_samples: int) -> dict:
    """Rewrite dataset.json from disk at the end of a run; a complete dataset keeps no work/ folder."""
    manifest = write_manifest(root, cfg, num_samples)
    log.info("manifest: %s", json.dumps(manifest["counts"], sort_keys=True))
    if manifest["status"] == "complete":
        shutil.rmtree(root / WORK_DIR, ignore_errors=True)
    return manifest


def generate(plan: Plan) -> int:
    existing = list_samples(plan.root)
    todo = [i for i in plan.indices if i not in existing]
    seed, fractions = plan.cfg.dataset.seed, plan.cfg.dataset.split_fractions
    jobs = [SampleJob(str(plan.root), i, plan.cfg, plan.runtime, split_of(i, seed, fractions), plan.threads)
            for i in todo]
    log.info("start: %d of %d samples to make (%s, seed %d, backend %s, %d workers x %d threads)", len(todo),
             len(plan.indices), plan.cfg.name, plan.cfg.dataset.seed, plan.backend, plan.workers, plan.threads)
    progress = Progress(plan, len(plan.indices) - len(todo))
    retries = plan.cfg.dataset.max_retries
    try:
        if plan.backend == "ray":
            run_ray(jobs, plan.ray_address, plan.threads, retries, progress, progress.refresh)
        else:
            run_pool(jobs, plan.workers, plan.threads, retries, progress, progress.refresh)
    finally:
        progress.bar.close()
        manifest = finish_manifest(plan.root, plan.cfg, plan.num_samples)
    failed = progress.counts["failed"]
    missing = [i for i in plan.indices if not sample_path(plan.root, i).exists()]
    print(f"eventkubric-gen: {progress.counts['done']} made, {len(plan.indices) - len(todo)} already there, "
          f"{failed} failed; {manifest['counts']['samples']}/{plan.num_samples} samples in {plan.root} "
          f"({manifest['status']})")
    return 0 if not missing else 1
