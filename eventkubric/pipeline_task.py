"""One sample through stages 1-7: the task every backend (serial, process pool, Ray) runs unchanged.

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
from typing import Any, Iterator

import h5py
import numpy as np

from eventkubric import __version__, crash
from eventkubric.config import Config, config_from_dict
from eventkubric.contract.schema import ANNOTATIONS, FORMAT_VERSION, FRAMES, annotation_key
from eventkubric.dataset.digest import content_digests
from eventkubric.dataset.manifest import failure_path
from eventkubric.dataset.sample import (STAGE_LOG, WORK_DIR, pack, publish, sample_name, sample_path,
                                        write_json_atomic)
from eventkubric.errors import EventKubricError, RenderError, SampleError, SimulationError
from eventkubric.native_output import native_output_to
from eventkubric.seeding import stage_rng

# Errors that belong to one seed (a scene that cannot be placed, a crashed render): worth another seed.
# Any other EventKubricError (config, assets, weights, contract) is the user's to fix and stops the run.
RETRYABLE = (SimulationError, RenderError, SampleError)


@dataclass(frozen=True)
class SampleJob:
    """Everything a worker needs for one sample; plain data, so it pickles to any backend."""

    root: str
    index: int
    config: dict[str, Any]  # the dataset's config (Config.to_dict()), stored in the sample's attrs
    split: str
    threads: int  # CPU threads this task may use (renderer, torch)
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


class TimedIterator:
    """Wraps the upsampler's generator to measure the time spent producing frames, so the interleaved
    upsample and event stages can be timed apart."""

    def __init__(self, iterator: Iterator[Any]):
        self.iterator, self.seconds = iterator, 0.0

    def __iter__(self) -> "TimedIterator":
        return self

    def __next__(self) -> Any:
        start = time.perf_counter()
        crash.mark_stage("upsample")
        try:
            return next(self.iterator)
        finally:
            self.seconds += time.perf_counter() - start
            crash.mark_stage("events")


class StageClock:
    """Wall seconds per stage, and the stage this process is in, named if the process crashes there."""

    def __init__(self) -> None:
        self.timings: dict[str, float] = {}
        self._last, self._current = time.perf_counter(), ""

    def enter(self, stage: str) -> None:
        """Charge the time since the last call to the stage that just ended; `stage` ('' for none) begins."""
        now = time.perf_counter()
        if self._current:
            self.timings[self._current] = self.timings.get(self._current, 0.0) + now - self._last
        self._last, self._current = now, stage
        if stage:
            crash.mark_stage(stage)


def _set_threads(threads: int) -> None:
    if "torch" in sys.modules:
        sys.modules["torch"].set_num_threads(threads)


def build_sample(cfg: Config, dataset_cfg: dict[str, Any], index: int, seed: int, attempt: int, split: str,
                 work: Path) -> tuple[Path, dict[str, float]]:
    """Run stages 1-7 for one seed into `work/`; returns the packed file (not yet published) and timings."""
    from eventkubric.render import render_sample
    from eventkubric.scene import sample_scene, simulate

    _set_threads(cfg.render.threads)
    clock = StageClock()
    clock.enter("scene")
    spec = sample_scene(cfg, seed, index)
    clock.enter("simulate")
    trajectories = simulate(spec, cfg)
    clock.enter("render")
    packed = work / "packed.h5"
    with h5py.File(work / "work.h5", "w") as h5:
        render_sample(spec, trajectories, cfg, h5)
        attrs = {"index": index, "seed": seed, "dataset_seed": cfg.dataset.seed, "attempt": attempt,
                 "split": split, "config": json.dumps(dataset_cfg, sort_keys=True)}
        upsample_seconds = finish_sample(h5, cfg, attrs, packed, clock)
    timings = dict(clock.timings, upsample=upsample_seconds,
                   events=clock.timings["events"] - upsample_seconds)
    with h5py.File(packed, "r+") as out:
        out.attrs["timings"] = json.dumps(timings, sort_keys=True)
        out.attrs["content_sha256"] = json.dumps(content_digests(out), sort_keys=True)
    return packed, timings


def finish_sample(h5: h5py.File, cfg: Config, attrs: dict[str, Any], packed: Path, clock: StageClock) -> float:
    """Stages 4-7 on a file that holds the rendered frames: upsample and events (interleaved), tracks,
    pack into `packed`. `attrs` holds index, seed and the rest of the sample's own attributes. `clock`
    enters each stage; returns the seconds spent upsampling (included in clock's 'events')."""
    from eventkubric.events import sample_thresholds, write_events
    from eventkubric.tracks import compute_tracks, write_tracks
    from eventkubric.upsample import upsample_frames

    seed, index = attrs["seed"], attrs["index"]
    clock.enter("events")
    events_rng = stage_rng(seed, index, "events")
    c_pos, c_neg = sample_thresholds(events_rng, cfg.events)
    frames = TimedIterator(upsample_frames(h5[FRAMES], cfg))
    num_events = write_events(frames, h5, cfg.events, c_pos, c_neg, events_rng)
    clock.enter("tracks")
    write_tracks(h5, compute_tracks(h5, cfg.tracks, stage_rng(seed, index, "tracks")),
                 cfg.output.compression_level)
    clock.enter("pack")
    drop = [annotation_key(name) for name in ANNOTATIONS if name not in cfg.output.annotations]
    pack(h5, packed, drop, {"format_version": FORMAT_VERSION, "eventkubric_version": __version__, **attrs,
                            "num_events": int(num_events), "contrast_threshold_pos": float(c_pos),
                            "contrast_threshold_neg": float(c_neg)})
    clock.enter("")
    return frames.seconds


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
    cfg = config_from_dict(job.config)
    cfg.render.threads = job.threads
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
                    packed, outcome.timings = build_sample(cfg, job.config, job.index, seed, attempt,
                                                           job.split, work)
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
    spinning OpenMP threads made the RIFE upsampler 8x slower (27.7 s vs 3.3 s per preview sample)."""
    os.environ.update({name: str(threads) for name in ("OMP_NUM_THREADS", "MKL_NUM_THREADS",
                                                       "OPENBLAS_NUM_THREADS")})
    os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")
