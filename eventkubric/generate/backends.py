"""Where sample tasks run: in a pool of local worker processes (one for `--workers 1`) or on a Ray cluster.

Every backend runs the same `generate_sample` task on the same `SampleJob`s, always in a child process
(`generate.worker`), so they produce identical samples and a native crash ends only that child. A crash is
not the seed's fault: the sample goes to a fresh child with the SAME seed (so the retry makes the bytes an
uncrashed run makes), up to `dataset.max_retries` times, and is recorded failed after that.
"""

from __future__ import annotations

import logging
from dataclasses import replace
from multiprocessing.connection import wait
from pathlib import Path
from typing import Callable, Iterable

from eventkubric.errors import DatasetError
from eventkubric.generate.task import SampleJob, SampleOutcome, record_failure
from eventkubric.generate.worker import WorkerProcess, run_in_cached_worker

OnOutcome = Callable[[SampleOutcome], None]
OnWait = Callable[[], None]
POLL_S = 5.0  # how often a waiting backend calls `on_wait` (the progress bar's refresh)
RAY_START_TRIES = 3  # starts of a local Ray node before giving up (start_ray)


def _crashed(job: SampleJob, max_retries: int, reason: str) -> tuple[SampleJob | None, SampleOutcome | None]:
    """After a child died on `job`: the same job to resubmit (same seed), or the outcome recording it failed."""
    error = f"worker process died ({reason})"
    errors = (*job.errors, error)
    log = logging.getLogger("eventkubric.gen")
    if job.crashes < max_retries:
        log.warning("sample %06d: %s; retrying with the same seed", job.index, error)
        return replace(job, crashes=job.crashes + 1, errors=errors), None
    log.warning("sample %06d: %s", job.index, error)
    record_failure(Path(job.root), job.index, list(errors))
    return None, SampleOutcome(job.index, "failed", attempts=len(errors))  # its errors are logged above


def run_pool(jobs: Iterable[SampleJob], workers: int, threads: int, max_retries: int,
             on_outcome: OnOutcome, on_wait: OnWait | None = None) -> None:
    """`workers` spawned processes (each its own Blender), fed one sample at a time; `on_wait` is called
    every POLL_S seconds while they work."""
    queue = list(jobs)
    queue.reverse()
    pool = [WorkerProcess(threads) for _ in range(min(workers, len(queue)))]
    clean = False
    try:
        for worker in pool:
            if queue:
                worker.submit(queue.pop())
        while any(w.job is not None for w in pool):
            ready = wait([handle for w in pool if w.job is not None for handle in w.handles()], POLL_S)
            if not ready and on_wait is not None:
                on_wait()
            for i, worker in enumerate(pool):
                if worker.job is None or not set(worker.handles()) & set(ready):
                    continue
                job, result = worker.job, worker.collect()
                worker.job = None
                outcome = result
                if isinstance(result, str):
                    retry, outcome = _crashed(job, max_retries, result)
                    pool[i] = worker = WorkerProcess(threads)
                    if retry is not None:
                        queue.append(retry)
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


def start_ray(ray, address: str | None, tries: int = RAY_START_TRIES) -> None:
    """`ray.init`, tried again after a failed start of a local node.

    Ray waits a fixed 30 s for a new node's raylet to register (ray/_private/node.py); on a machine whose
    cores are saturated that wait runs out and the first start fails though a second one succeeds. A
    cluster given by `address` is connected to once: its failure is not load on this machine.
    """
    for attempt in range(1, tries + 1):
        try:
            # No runtime_env: it costs seconds per worker; the task sets its own thread counts (render, torch).
            ray.init(address=address, include_dashboard=False, log_to_driver=False,
                     logging_level=logging.WARNING)
            return
        except Exception as exc:  # Ray raises a bare Exception when the node times out during start-up
            ray.shutdown()  # what the failed start left running
            reason = (str(exc).splitlines() or [type(exc).__name__])[0]
            if address is not None or attempt == tries:
                raise DatasetError(f"--backend ray: Ray did not start ({reason}); retry when the machine is "
                                   "less loaded, check --ray-address, or use --backend local") from None
            logging.getLogger("eventkubric.gen").warning("Ray did not start (%s); trying again (%d of %d)",
                                                         reason, attempt + 1, tries)


def run_ray(jobs: Iterable[SampleJob], address: str | None, threads: int, max_retries: int,
            on_outcome: OnOutcome, on_wait: OnWait | None = None) -> None:
    """Each sample is a Ray task asking for `threads` CPUs, run in a child of the Ray worker; `address=None`
    starts a local Ray instance."""
    ray = import_ray()
    started_here = not ray.is_initialized()
    if started_here:
        start_ray(ray, address)
    task = ray.remote(num_cpus=threads, max_retries=0)(run_in_cached_worker)
    pending = {task.remote(job): job for job in jobs}
    try:
        while pending:
            ready, _ = ray.wait(list(pending), num_returns=1, timeout=POLL_S)
            if not ready and on_wait is not None:
                on_wait()
            for ref in ready:
                job = pending.pop(ref)
                try:
                    outcome = ray.get(ref)
                except (ray.exceptions.WorkerCrashedError, ray.exceptions.RayTaskError,
                        ray.exceptions.NodeDiedError, ray.exceptions.OutOfMemoryError) as exc:
                    outcome = f"the Ray worker itself died: {type(exc).__name__}"
                if isinstance(outcome, str):
                    retry, outcome = _crashed(job, max_retries, outcome)
                    if retry is not None:
                        pending[task.remote(retry)] = retry
                if outcome is not None:
                    on_outcome(outcome)
    finally:
        for ref in pending:
            ray.cancel(ref, force=True)
        if started_here:
            ray.shutdown()
