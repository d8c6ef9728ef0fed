"""Where sample tasks run: in this process, in a pool of local worker processes, or on a Ray cluster.

Every backend runs the same `generate_sample` task on the same `SampleJob`s, so they produce identical
samples. A worker process that dies mid-sample (a segfaulting renderer, the OOM killer) costs that sample
one attempt; the sample goes to a fresh worker with its next seed, or is recorded failed after the last.
"""

from __future__ import annotations

import ctypes
import logging
import multiprocessing as mp
import signal
from dataclasses import replace
from multiprocessing.connection import Connection, wait
from pathlib import Path
from typing import Callable, Iterable

from eventkubric.errors import DatasetError
from eventkubric.pipeline_task import (SampleJob, SampleOutcome, apply_worker_environment, generate_sample,
                                       record_failure)

OnOutcome = Callable[[SampleOutcome], None]


def _crashed(job: SampleJob, max_retries: int, reason: str) -> tuple[SampleJob | None, SampleOutcome | None]:
    """After a worker died on `job`: the job to resubmit, or the outcome recording it failed."""
    error = f"attempt {job.first_attempt}: worker process died ({reason})"
    logging.getLogger("eventkubric.gen").warning("sample %06d: %s", job.index, error)
    if job.first_attempt < max_retries:
        return replace(job, first_attempt=job.first_attempt + 1), None
    record_failure(Path(job.root), job.index, [error])
    return None, SampleOutcome(job.index, "failed", attempts=1, errors=[error])


def run_serial(jobs: Iterable[SampleJob], threads: int, on_outcome: OnOutcome) -> None:
    """In this process (`--workers 1`): no start-up cost, but a crashing renderer ends the run."""
    apply_worker_environment(threads)
    for job in jobs:
        on_outcome(generate_sample(job))


def _die_with_parent() -> None:
    """Linux: have the kernel kill this worker when the generating process dies (even by kill -9)."""
    try:
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass


def _worker_main(conn: Connection, threads: int) -> None:
    _die_with_parent()
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is handled once, by the parent
    apply_worker_environment(threads)
    while True:
        job = conn.recv()
        if job is None:
            return
        conn.send(generate_sample(job))


class _Worker:
    def __init__(self, ctx, threads: int):
        self.conn, child = ctx.Pipe()
        self.process = ctx.Process(target=_worker_main, args=(child, threads), daemon=True)
        self.process.start()
        child.close()
        self.job: SampleJob | None = None

    def submit(self, job: SampleJob) -> None:
        self.job = job
        self.conn.send(job)

    def stop(self, kill: bool) -> None:
        if kill:
            self.process.kill()
        else:
            try:
                self.conn.send(None)
            except (BrokenPipeError, OSError):
                pass
        self.process.join(timeout=None if not kill else 5)


def run_pool(jobs: Iterable[SampleJob], workers: int, threads: int, max_retries: int,
             on_outcome: OnOutcome) -> None:
    """`workers` spawned processes (each its own Blender), fed one sample at a time."""
    ctx = mp.get_context("spawn")
    queue = list(jobs)
    queue.reverse()
    pool = [_Worker(ctx, threads) for _ in range(min(workers, len(queue)))]
    clean = False
    try:
        for worker in pool:
            if queue:
                worker.submit(queue.pop())
        while any(w.job is not None for w in pool):
            busy = [w for w in pool if w.job is not None]
            ready = wait([w.conn for w in busy] + [w.process.sentinel for w in busy])
            for i, worker in enumerate(pool):
                if worker.job is None or (worker.conn not in ready and worker.process.sentinel not in ready):
                    continue
                job = worker.job
                try:
                    outcome = worker.conn.recv()
                except (EOFError, OSError):
                    worker.process.join()
                    retry, outcome = _crashed(job, max_retries, f"exit code {worker.process.exitcode}")
                    pool[i] = worker = _Worker(ctx, threads)
                    if retry is not None:
                        queue.append(retry)
                worker.job = None
                if outcome is not None:
                    on_outcome(outcome)
                if queue:
                    worker.submit(queue.pop())
        clean = True
    finally:
        for worker in pool:
            worker.stop(kill=not clean)


def import_ray():
    try:
        import ray
    except ImportError:
        raise DatasetError("--backend ray needs Ray: pip install 'eventkubric[ray]' (or use --backend local)") \
            from None
    return ray


def run_ray(jobs: Iterable[SampleJob], address: str | None, threads: int, max_retries: int,
            on_outcome: OnOutcome) -> None:
    """Each sample is a Ray task asking for `threads` CPUs; `address=None` starts a local Ray instance."""
    ray = import_ray()
    started_here = not ray.is_initialized()
    if started_here:
        # No runtime_env: it costs seconds per worker; the task sets its own thread counts (render, torch).
        ray.init(address=address, include_dashboard=False, log_to_driver=False,
                 logging_level=logging.WARNING)
    task = ray.remote(num_cpus=threads, max_retries=0)(generate_sample)
    pending = {task.remote(job): job for job in jobs}
    try:
        while pending:
            ready, _ = ray.wait(list(pending), num_returns=1)
            for ref in ready:
                job = pending.pop(ref)
                try:
                    outcome = ray.get(ref)
                except (ray.exceptions.WorkerCrashedError, ray.exceptions.RayTaskError,
                        ray.exceptions.NodeDiedError, ray.exceptions.OutOfMemoryError) as exc:
                    retry, outcome = _crashed(job, max_retries, type(exc).__name__)
                    if retry is not None:
                        pending[task.remote(retry)] = retry
                if outcome is not None:
                    on_outcome(outcome)
    finally:
        for ref in pending:
            ray.cancel(ref, force=True)
        if started_here:
            ray.shutdown()
