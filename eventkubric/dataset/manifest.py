"""The dataset manifest `dataset.json` and the split files `splits/{train,val,test}.txt`.

Both are rebuilt from what is on disk (published samples, failure records), so any process - one run,
one of several shards, a resumed run - can rewrite them and the last writer leaves the complete picture.
The names and the split-file format are `contract.layout`'s.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from eventkubric import __version__
from eventkubric.config.settings import Config
from eventkubric.contract.event_window import EventWindow
from eventkubric.contract.layout import (FAILED_DIR, MANIFEST, SPLITS, SUFFIX, list_samples, split_path,
                                         split_text)
from eventkubric.contract.sample_file import open_sample
from eventkubric.contract.schema import ATTR, EVENTS, FORMAT_VERSION, TRACK_POINTS
from eventkubric.dataset.pack import write_json_atomic, write_text_atomic
from eventkubric.errors import DatasetError, SampleError
from eventkubric.seeding import stage_rng


def split_of(index: int, seed: int, fractions: tuple[float, float, float]) -> str:
    """The split of sample `index`, from (seed, index) alone: one uniform draw against the cumulative
    fractions, so each split holds its fraction in expectation and a sample keeps its split however many
    samples the dataset has (it can grow; no sample moves between train and test)."""
    draw = stage_rng(seed, index, "split").random()
    position = int(np.searchsorted(np.cumsum(fractions), draw, side="right"))
    return SPLITS[min(position, len(SPLITS) - 1)]


def identity(cfg: Config) -> dict[str, Any]:
    """What makes two runs the same dataset: the config (its source name aside: it changes no sample).
    The sample count is not part of it: sample i depends on (config, seed, i) alone, so a dataset grows."""
    config = cfg.to_dict()
    config.pop("name", None)
    return {"config": config}


def read_manifest(root: str | Path) -> dict[str, Any] | None:
    path = Path(root) / MANIFEST
    if not path.exists():
        return None
    try:
        return json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise DatasetError(f"'{path}' is unreadable ({exc}); fix it or rerun with --overwrite") from None


def read_failures(root: str | Path) -> dict[str, Any]:
    folder = Path(root) / FAILED_DIR
    records: dict[str, Any] = {}
    if folder.is_dir():
        for path in sorted(folder.glob("sample_*.json")):
            try:
                records[path.stem] = json.loads(path.read_text())
            except (OSError, json.JSONDecodeError):
                continue
    return records


def _sample_entry(path: Path, previous: dict[str, Any]) -> dict[str, Any]:
    """What the manifest says of one sample; for a file that became unreadable, the seed and content
    digests recorded while it was intact are kept, so `validate --repair` can remake and check it."""
    try:
        with open_sample(path) as h5:
            return {
                "split": str(h5.attrs.get(ATTR.split, "")),
                "seed": int(h5.attrs.get(ATTR.seed, -1)),
                "events": len(EventWindow(h5)) if EVENTS in h5 else 0,
                "tracks": int(h5[TRACK_POINTS.key].shape[0]) if TRACK_POINTS.key in h5 else 0,
                "file_bytes": path.stat().st_size,
                "timings": json.loads(h5.attrs.get(ATTR.timings, "{}")),
                "content_sha256": json.loads(h5.attrs.get(ATTR.content_sha256, "{}")),
            }
    except (SampleError, OSError, KeyError, ValueError) as exc:
        kept = {key: previous[key] for key in ("seed", "content_sha256") if key in previous}
        return {"unreadable": str(exc), **kept}


def recorded_split(manifest: dict[str, Any], name: str) -> str | None:
    """The split file a manifest lists sample `name` (sample_XXXXXX) in, if any."""
    listed = manifest.get("splits", {})
    return next((split for split in SPLITS if f"{name}{SUFFIX}" in listed.get(split, [])), None)


def write_manifest(root: str | Path, cfg: Config, num_samples: int, status: str = "") -> dict[str, Any]:
    """Rebuild dataset.json and splits/*.txt from the samples and failure records under `root`.

    Each sample is listed in the split its file records (an unreadable one: where the manifest listed
    it), so rewriting never moves a sample; `num_samples` never shrinks below what the manifest says
    (a shard of a smaller run finishing after a larger one keeps the larger count)."""
    root = Path(root)
    try:
        old = read_manifest(root) or {}
    except DatasetError:
        old = {}
    previous = old.get("samples", {})
    num_samples = max(num_samples, int(old.get("num_samples", 0)))
    present = {i: p for i, p in list_samples(root).items() if i < num_samples}
    failures = {k: v for k, v in read_failures(root).items()
                if int(k.removeprefix("sample_")) < num_samples
                and int(k.removeprefix("sample_")) not in present}
    entries = {path.stem: _sample_entry(path, previous.get(path.stem, {})) for path in present.values()}
    assignment = {i: entries[p.stem].get("split") or recorded_split(old, p.stem)
                  or split_of(i, cfg.dataset.seed, cfg.dataset.split_fractions) for i, p in present.items()}
    splits = {s: [i for i in present if assignment[i] == s] for s in SPLITS}
    missing = num_samples - len(present) - len(failures)
    manifest = {
        "format_version": FORMAT_VERSION,
        "eventkubric_version": __version__,
        "name": cfg.name,
        "seed": cfg.dataset.seed,
        **identity(cfg),
        "num_samples": num_samples,
        "status": status or ("complete" if len(present) == num_samples else "incomplete"),
        "counts": {"samples": len(present), "failed": len(failures), "missing": missing,
                   **{s: len(v) for s, v in splits.items()}},
        "splits": {s: split_text(v).split() for s, v in splits.items()},
        "samples": entries,
        "failed": failures,
    }
    for split, indices in splits.items():
        split_path(root, split).parent.mkdir(exist_ok=True)
        write_text_atomic(split_path(root, split), split_text(indices))
    write_json_atomic(root / MANIFEST, manifest)
    return manifest
