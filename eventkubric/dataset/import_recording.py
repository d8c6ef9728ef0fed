"""`eventkubric import FILE OUT`: a real event recording becomes an events-only sample of the contract
(`contract.recording`), which validate, preview, stats, export and the loader read like a generated one.

The events keep their values; two things change, both recorded: times start at 0 (attr `time_origin_us`
holds the recording's own time of the first event), and events of the same microsecond are put in pixel
order (y * width + x, stable), the order format 2's millisecond blocks store. OUT ending in `.h5` is the
sample file; any other OUT is a dataset folder, where the recording becomes the next sample of split
`test` (dataset.json and splits/ rewritten), so stats and the loader take it as they take a dataset.
"""

from __future__ import annotations

import argparse
import json
import re
from pathlib import Path
from typing import Any

import h5py
import numpy as np

from eventkubric import __version__
from eventkubric.atomic import atomic_path
from eventkubric.contract import h5io
from eventkubric.contract.event_codec import write_block_events
from eventkubric.contract.layout import MANIFEST, SPLITS, list_samples, sample_path, split_path, split_text
from eventkubric.contract.recording import RECORDING_FPS, clock_frames
from eventkubric.contract.schema import ATTR, FORMAT_VERSION, RECORDING
from eventkubric.dataset.import_formats import READERS, Recording, read_recording
from eventkubric.dataset.pack import write_json_atomic, write_text_atomic
from eventkubric.errors import InputError
from eventkubric.upsample.weights import sha256_of  # the one file digest


def contract_order(events: np.ndarray, width: int) -> np.ndarray:
    """The events sorted by (t, y * width + x), stably: how a sample stores them."""
    pixel = events["y"].astype(np.int64) * width + events["x"]
    return events[np.lexsort((pixel, events["t"]))]


def ms_index(t: np.ndarray) -> np.ndarray:
    """ms_to_idx of sorted times: the first event at or after each millisecond up to the last event's."""
    last_ms = int(t[-1]) // 1000 if len(t) else 0
    return np.searchsorted(t, np.arange(last_ms + 1, dtype=np.int64) * 1000, side="left")


def write_recording(recording: Recording, source: Path, target: Path, index: int = 0) -> dict[str, Any]:
    """Write the events-only sample at `target` (atomically); returns what its `source` attr says."""
    events = recording.events
    if not len(events):
        raise InputError(f"{source}: holds no CD events; nothing to import")
    origin = int(events["t"].min())
    events = events.copy()
    events["t"] -= origin
    reordered = int(np.count_nonzero(np.diff(events["t"]) < 0))
    events = contract_order(events, recording.width)
    info = {"file": source.name, "sha256": sha256_of(source), "format": recording.format, "reader": recording.reader,
            "header": recording.header, "sensor_size": [recording.width, recording.height],
            "sensor_size_from": recording.size_from, "num_events": len(events),
            "time_steps_back": reordered, "duration_us": int(events["t"][-1])}
    attrs = {ATTR.format_version: FORMAT_VERSION, ATTR.eventkubric_version: __version__, ATTR.kind: RECORDING,
             ATTR.index: index, ATTR.width: recording.width, ATTR.height: recording.height,
             ATTR.fps: RECORDING_FPS, ATTR.num_frames: clock_frames(int(events["t"][-1])),
             ATTR.source: json.dumps(info, sort_keys=True), ATTR.time_origin_us: origin}
    target.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(target) as tmp, h5py.File(tmp, "w") as h5:
        h5.attrs.update(attrs)
        write_block_events(h5, events, ms_index(events["t"]), recording.width, **h5io.compression(5))
    return info


def add_to_dataset(root: Path, recording: Recording, source: Path) -> tuple[Path, dict[str, Any]]:
    """The recording as the next sample of dataset folder `root`, every recording listed in split test."""
    manifest = root / MANIFEST
    previous = json.loads(manifest.read_text()) if manifest.is_file() else {"recordings": {}}
    if "recordings" not in previous:
        raise InputError(f"'{root}' holds a generated dataset; import recordings into a folder of their own")
    present = list_samples(root)
    index = max(present, default=-1) + 1
    target = sample_path(root, index)
    info = write_recording(recording, source, target, index)
    indices = [*present, index]
    for split in SPLITS:
        split_path(root, split).parent.mkdir(exist_ok=True)
        write_text_atomic(split_path(root, split), split_text(indices if split == "test" else []))
    write_json_atomic(manifest, {"kind": "recordings", "format_version": FORMAT_VERSION,
                                 "eventkubric_version": __version__, "num_samples": len(indices),
                                 "recordings": {**previous["recordings"], target.stem: info}})
    return target, info


def parse_size(text: str | None) -> tuple[int, int] | None:
    if text is None:
        return None
    match = re.fullmatch(r"(\d+)x(\d+)", text)
    if not match or min(int(match[1]), int(match[2])) < 1:
        raise InputError(f"--size '{text}' is not WIDTHxHEIGHT in pixels, e.g. 1280x720")
    return int(match[1]), int(match[2])


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("file", help=f"a recording: {', '.join(READERS)}")
    parser.add_argument("out", help="OUT.h5: the sample file; otherwise a dataset folder to add it to")
    parser.add_argument("--size", default=None, help="sensor WIDTHxHEIGHT, where the file does not say it")


def run(args: argparse.Namespace) -> int:
    source, out = Path(args.file), Path(args.out)
    if out.exists() and out.is_file() != (out.suffix == ".h5"):
        raise InputError(f"'{out}' exists and is not what OUT names (a .h5 sample file or a dataset folder)")
    recording = read_recording(source, parse_size(args.size))
    if out.suffix == ".h5":
        target, info = out, write_recording(recording, source, out)
    else:
        target, info = add_to_dataset(out, recording, source)
    print(f"imported {info['num_events']} events ({info['duration_us'] / 1e6:.3f} s, {recording.width}x"
          f"{recording.height}, {recording.format} read by {recording.reader}) into {target}")
    return 0
