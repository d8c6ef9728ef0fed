"""One sample through the stage chain (`eventkubric.generate.chain`): the task every backend (serial, process
pool, Ray) runs unchanged.

The task is idempotent and safe to kill at any moment: it works in `DATASET/work/sample_XXXXXX/` under an
exclusive lock, cleans what a killed predecessor left there, and publishes the finished file with one
atomic rename. A failing attempt is retried with the next seed of the sample's own seed sequence.
"""

from __future__ import annotations

import fcntl
import json
import os
import shutil
import sys
import time
import traceback
from contextlib import contextmanager
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Iterator

import h5py
import numpy as np

from eventkubric.config.runtime import Runtime, with_runtime
from eventkubric.config.settings import Config
from eventkubric.contract.layout import (LOG_FILE, PROGRESS_FILE, STAGE_LOG, WORK_DIR, failure_path, sample_name,
                                         sample_path)
from eventkubric.contract.schema import ATTR
from eventkubric.dataset.digest import content_digests
from eventkubric.dataset.pack import publish, write_json_atomic
from eventkubric.errors import EventKubricError, RenderError, SampleError, SimulationError
from eventkubric.generate.chain import SampleKey, StageClock, run_chain, sample_attrs, scene_to_render, tracks_to_pack
from eventkubric.generate.progress import SampleProgress
from eventkubric.native_output import native_output_to

# Errors that belong to one seed (a scene that cannot be placed, a crashed render): worth another seed.
# Any other EventKubricError (config, assets, weights, contract) is the user's to fix and stops the run.
RETRYABLE = (SimulationError, RenderError, SampleError)


@dataclass(frozen=True)
class SampleJob:
    """Everything a worker needs for one sample; plain data, so it pickles to any backend."""

    root: str
    index: int
    config: Config  # the dataset's config
    runtime: Runtime  # the run's settings as the user gave them, recorded beside the config in the attrs
    split: str
    threads: int  # CPU threads this task may use (renderer, torch): runtime.render.threads resolved
    first_attempt: int = 0  # the attempt (so the seed) to start at: > 0 to remake a sample of a later seed
    crashes: int = 0  # how many child processes died on this sample so far (each costs one retry)
    errors: tuple[str, ...] = ()  # what those crashes were, for the failure record


@dataclass
class SampleOutcome:
    index: int
    status: str  # "done" | "exists" | "failed" | "fatal"
    attempts: int = 0
    seconds: float = 0.0
    timings: dict[str, float] = field(default_factory=dict)
    errors: list[str] = field(default_factory=list)


def attempt_seed(dataset_seed: int, index: int, attempt: int) -> int:
    """Seed of attempt `attempt`: the dataset seed first (so a sample is reproducible from it alone),
    then the sample's own sequence, independent of every other sample's."""
    if attempt == 0:
        return dataset_seed
    return int(np.random.SeedSequence([dataset_seed, index, attempt]).generate_state(1, np.uint64)[0]) >> 1


@contextmanager
def sample_lock(root: Path, index: int) -> Iterator[None]:
    """Exclusive per-sample lock; the kernel drops it when its holder dies, even by kill -9."""
    folder = root / WORK_DIR
    folder.mkdir(parents=True, exist_ok=True)
    with open(folder / f"{sample_name(index)}.lock", "a") as handle:
        fcntl.flock(handle, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(handle, fcntl.LOCK_UN)


def _set_threads(threads: int) -> None:
    if "torch" in sys.modules:
        sys.modules["torch"].set_num_threads(threads)


def build_sample(job: SampleJob, seed: int, attempt: int, work: Path) -> tuple[Path, dict[str, float]]:
    """Run the whole stage chain for one seed into `work/`; returns the packed file (not yet published)
    and the stage timings."""
    cfg, key = job.config, SampleKey(seed, job.index)
    _set_threads(job.threads)
    root = Path(job.root)
    progress = SampleProgress(sample_name(job.index), (root / LOG_FILE, root / STAGE_LOG), work / PROGRESS_FILE)
    clock = StageClock(progress)
    packed = work / "packed.h5"
    settings = json.dumps(with_runtime(cfg.to_dict(), job.runtime), sort_keys=True)
    with h5py.File(work / "work.h5", "w") as h5:
        attrs = sample_attrs(key, cfg, attempt, job.split, settings)
        stages = [*scene_to_render(h5, job.threads, progress),
                  *tracks_to_pack(h5, packed, attrs, job.runtime.events.device, clock, job.threads)]
        run_chain(stages, key, cfg, key, clock)
    progress.finish(clock.timings, clock.cpu)
    with h5py.File(packed, "r+") as out:
        out.attrs[ATTR.timings] = json.dumps(clock.timings, sort_keys=True)
        out.attrs[ATTR.content_sha256] = json.dumps(content_digests(out), sort_keys=True)
    return packed, clock.timings


def describe_error(exc: BaseException) -> str:
    """One line: the type, the first line of the message and where it was raised."""
    first = str(exc).splitlines()[0] if str(exc) else ""
    where = traceback.extract_tb(exc.__traceback__)[-1] if exc.__traceback__ else None
    place = f" at {Path(where.filename).name}:{where.lineno}" if where else ""
    return f"{type(exc).__name__}: {first}{place}"


def generate_sample(job: SampleJob) -> SampleOutcome:
    """Make sure sample `job.index` exists under its final name; never raises for per-sample failures."""
    root = Path(job.root)
    started = time.perf_counter()
    cfg = job.config
    max_retries = cfg.dataset.max_retries
    outcome = SampleOutcome(job.index, "failed", attempts=len(job.errors))  # crashes were logged already
    work = root / WORK_DIR / sample_name(job.index)
    with sample_lock(root, job.index):
        if sample_path(root, job.index).exists():
            shutil.rmtree(work, ignore_errors=True)
            return replace(outcome, status="exists")
        for attempt in range(job.first_attempt, max(job.first_attempt + 1, max_retries + 1 - job.crashes)):
            seed = attempt_seed(cfg.dataset.seed, job.index, attempt)
            shutil.rmtree(work, ignore_errors=True)
            work.mkdir(parents=True)
            outcome.attempts += 1
            try:
                with native_output_to(root / STAGE_LOG):  # what stages print from C (Blender's lines)
                    packed, outcome.timings = build_sample(job, seed, attempt, work)
            except RETRYABLE as exc:
                outcome.errors.append(f"attempt {attempt} (seed {seed}): {describe_error(exc)}")
                continue
            except EventKubricError as exc:
                shutil.rmtree(work, ignore_errors=True)
                return replace(outcome, status="fatal", errors=[str(exc)])
            except Exception as exc:  # a crashed stage (e.g. Blender) is one failed attempt, not the run's end
                outcome.errors.append(f"attempt {attempt} (seed {seed}): {describe_error(exc)}")
                continue
            publish(packed, root, job.index)
            shutil.rmtree(work, ignore_errors=True)
            failure_path(root, job.index).unlink(missing_ok=True)
            outcome.status = "done"
            break
        else:
            record_failure(root, job.index, [*job.errors, *outcome.errors])
        shutil.rmtree(work, ignore_errors=True)
    outcome.seconds = time.perf_counter() - started
    return outcome


def record_failure(root: Path, index: int, errors: list[str]) -> None:
    path = failure_path(root, index)
    path.parent.mkdir(exist_ok=True)
    write_json_atomic(path, {"index": index, "attempts": len(errors), "errors": errors})


def apply_worker_environment(threads: int) -> None:
    """Thread counts for a worker, set before numpy/torch/bpy are imported. OpenMP threads also sleep
    instead of spinning while idle: after Cycles has rendered with several threads in the same process,
    spinning OpenMP threads slow the RIFE upsampler several times over (docs/pipeline.md)."""
    os.environ.update({name: str(threads) for name in ("OMP_NUM_THREADS", "MKL_NUM_THREADS",
                                                       "OPENBLAS_NUM_THREADS")})
    os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")
