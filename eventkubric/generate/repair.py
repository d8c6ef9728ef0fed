"""`eventkubric validate DIR --repair`: regenerate exactly the samples that fail validation.

A sample is a pure function of (config, seed, index), so a file damaged after it was written (a zeroed
block, a truncation) is remade from what was recorded for it: the config and attempt (so the seed) from
its own attrs when they are still readable, else from `dataset.json`. The damaged file is first moved to
`DIR/damaged/`, the sample is regenerated in a child process like any gen sample, and its content digests
are compared with those recorded when it was first made (the `content_sha256` of its manifest entry).
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

from eventkubric.config.settings import settings_from_dict
from eventkubric.contract.layout import DAMAGED_DIR, MANIFEST, sample_index, sample_path
from eventkubric.contract.sample_file import open_sample
from eventkubric.contract.schema import ATTR
from eventkubric.dataset.checks import SampleReport
from eventkubric.dataset.manifest import read_manifest, recorded_split, split_of
from eventkubric.errors import DatasetError, SampleError
from eventkubric.generate.backends import run_pool
from eventkubric.generate.command import finish_manifest
from eventkubric.generate.task import SampleJob, SampleOutcome, attempt_seed


def readable_attrs(path: Path) -> dict[str, Any]:
    """The attrs repair needs, as far as the damaged file still yields them."""
    try:
        with open_sample(path) as h5:
            attrs = {key: h5.attrs[key] for key in ("seed", "attempt", "config", "content_sha256")
                     if key in h5.attrs}
    except (SampleError, OSError, KeyError, ValueError, RuntimeError):
        return {}
    for key in ("config", "content_sha256"):
        if key in attrs:
            try:
                attrs[key] = json.loads(attrs[key])
            except (TypeError, ValueError):
                del attrs[key]
    return attrs


def attempt_of(seed: int | None, dataset_seed: int, index: int, max_retries: int) -> int:
    """Which attempt drew `seed` (0 when unknown: what a fresh gen run starts with)."""
    for attempt in range(max_retries + 1):
        if seed is not None and attempt_seed(dataset_seed, index, attempt) == int(seed):
            return attempt
    return 0


def dataset_config(manifest: dict[str, Any], healthy: list[SampleReport]) -> dict[str, Any]:
    """The settings gen stored in its samples: a healthy sample's attrs, else rebuilt from the manifest
    (which leaves out the config's name and the runtime settings, none of which changes a sample)."""
    for report in healthy:
        config = readable_attrs(report.path).get("config")
        if config:
            return config
    config = json.loads(json.dumps(manifest["config"]))
    config["name"] = manifest.get("name", "")
    return config


def repair(root: Path, reports: list[SampleReport]) -> int:
    """Move damaged samples aside, regenerate them with their recorded seed, check their digests.
    Returns 0 when every damaged sample was remade with the digests recorded for it, 1 otherwise."""
    manifest = read_manifest(root)
    if manifest is None or "config" not in manifest:
        raise DatasetError(f"--repair needs the {MANIFEST} that eventkubric-gen wrote in '{root}'")
    damaged = [r for r in reports if not r.ok]
    if not damaged:
        print("repair: nothing to repair")
        return 0
    base = dataset_config(manifest, [r for r in reports if r.ok])
    cfg, runtime = settings_from_dict(base)
    num_samples = int(manifest["num_samples"])
    threads = runtime.render.threads or len(os.sched_getaffinity(0))
    (root / DAMAGED_DIR).mkdir(exist_ok=True)
    jobs, expected = [], {}
    for report in damaged:
        index = sample_index(report.path.name)
        attrs, entry = readable_attrs(report.path), manifest.get("samples", {}).get(report.path.stem, {})
        attempt = int(attrs[ATTR.attempt]) if ATTR.attempt in attrs else attempt_of(
            entry.get("seed"), cfg.dataset.seed, index, cfg.dataset.max_retries)
        expected[index] = entry.get("content_sha256") or attrs.get(ATTR.content_sha256) or {}
        os.replace(report.path, root / DAMAGED_DIR / report.path.name)
        job_cfg, job_runtime = settings_from_dict(attrs[ATTR.config]) if ATTR.config in attrs else (cfg, runtime)
        split = recorded_split(manifest, report.path.stem) or split_of(index, cfg.dataset.seed,
                                                                        cfg.dataset.split_fractions)
        jobs.append(SampleJob(str(root), index, job_cfg, job_runtime, split, threads, first_attempt=attempt))
    outcomes: dict[int, SampleOutcome] = {}
    run_pool(jobs, 1, threads, cfg.dataset.max_retries, lambda o: outcomes.setdefault(o.index, o))
    finish_manifest(root, cfg, num_samples)
    return 0 if all([_verdict(root, job, outcomes.get(job.index), expected[job.index]) for job in jobs]) else 1


def _verdict(root: Path, job: SampleJob, outcome: SampleOutcome | None, expected: dict[str, str]) -> bool:
    """Print what became of one damaged sample; True when it was remade with the recorded content."""
    name = sample_path(root, job.index).name
    if outcome is None or outcome.status != "done":
        print(f"repair: {name}: could not be regenerated ({'; '.join(outcome.errors) if outcome else 'no result'})")
        return False
    made = readable_attrs(sample_path(root, job.index)).get("content_sha256", {})
    if not expected:
        print(f"repair: {name}: regenerated (attempt {job.first_attempt}); no digest was recorded to compare")
        return False
    differ = sorted(group for group in set(expected) | set(made) if expected.get(group) != made.get(group))
    if differ:
        print(f"repair: {name}: regenerated, but {', '.join(differ)} differ from the recorded content")
        return False
    print(f"repair: {name}: regenerated (attempt {job.first_attempt}), content equals the recorded digests; "
          f"the damaged file is in {DAMAGED_DIR}/")
    return True
