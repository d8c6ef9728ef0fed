"""`eventkubric bench storage`: bytes and codec times of format 1 (float annotations, x/y/t/p columns) and
the format gen writes now (its keys say "format2": format 4 since issue 37; contract.codecs,
contract.event_codec) side by side on the same real sample, plus its events as
EVT 3.0 by an independent writer (faery, a test dependency: left out when it is not installed).

The sample is made by the stage chain gen runs (quick: smoke preset, else preview) unless
EVENTKUBRIC_STORAGE_SAMPLE names a sample file (of either format; from a format 2 file the format 1 copy
is rebuilt from decoded values, which the result notes). The paper-size figures are
projections, labelled so: each frames/* dataset's bytes per pixel-frame times 512x512x96, and bytes/event
times the 9.5 M events of the measured paper sample (docs/data.md, "Storage"); the paper-size decode time
is measured on a stand-in stream of that size, 4x4 tiles of the sample's events with each tile shifted
cyclically in time.
"""

from __future__ import annotations

import os
import tempfile
import time
from pathlib import Path
from typing import Any

import h5py
import numpy as np

from eventkubric.contract import h5io
from eventkubric.contract.codecs import read_frames
from eventkubric.contract.event_codec import LAYOUTS, event_storage, write_block_events
from eventkubric.contract.event_window import EventWindow
from eventkubric.contract.schema import ATTR, EVENTS, FIELDS, FRAME_PASSES, FRAMES, MS_TO_IDX
from eventkubric.dataset.pack import pack
from eventkubric.events.eventfile import EventWriter

PAPER = {"width": 512, "height": 512, "num_frames": 96, "num_events": 9_500_000}  # events: 28.5 MB / 3.0 B
WINDOWS = 200


def make_sample(root: Path, quick: bool) -> tuple[Path, Path]:
    """(the file whose frames and events are measured, the file whose attrs the copies get): the work
    file and packed sample of one sample made by the real stage chain (so format 1 gets the float
    annotations the stages wrote), or the file EVENTKUBRIC_STORAGE_SAMPLE names, twice."""
    given = os.environ.get("EVENTKUBRIC_STORAGE_SAMPLE")
    if given:
        return Path(given), Path(given)
    from eventkubric.config.runtime import Runtime
    from eventkubric.config.settings import load_config
    from eventkubric.generate.task import SampleJob, build_sample

    cfg = load_config("smoke" if quick else "preview")
    work = root / "work"
    work.mkdir()
    job = SampleJob(str(root), 0, cfg, Runtime(), "train", os.cpu_count() or 1)
    packed, _ = build_sample(job, cfg.dataset.seed, 0, work)
    return work / "work.h5", packed


def write_format1(source: h5py.File, attrs: dict[str, Any], target: Path, level: int = 5,
                  event_level: int = 1) -> float:
    """`source` in format 1 as gen wrote it before (float frames at `level`, event columns at the event
    stage's `event_level`) with the sample's `attrs`; returns the CPU seconds spent writing the events."""
    with h5py.File(target, "w") as out:
        out.attrs.update(attrs)
        out.attrs[ATTR.format_version] = 1
        for name, group in source.items():
            if name == EVENTS:
                window = EventWindow(group)
                events = window.read(0, len(window))
                start = time.process_time()
                with EventWriter(out, compression_level=event_level) as writer:
                    writer.append(events)
                    writer.close(int(len(window.ms_to_idx) * 1000 - 1))
                seconds = time.process_time() - start
            elif name == FRAMES:
                dest = out.create_group(FRAMES)
                for key in group:
                    field = FIELDS[f"{FRAMES}/{key}"]
                    data = group[key]
                    if field in FRAME_PASSES:
                        copy = h5io.frame_dataset(dest, key, data.shape[0], data.shape[1:], field.dtype, level)
                        for k in range(data.shape[0]):
                            copy[k] = read_frames(data, k)
                    else:
                        source.copy(data, dest, name=key)
            else:
                source.copy(group, out, name=name)
    return seconds


def sizes(path: Path) -> dict[str, Any]:
    """Stored bytes per dataset and per group, and bytes per event."""
    per_dataset: dict[str, int] = {}
    with h5py.File(path, "r") as h5:
        h5.visititems(lambda name, obj: per_dataset.__setitem__(name, obj.id.get_storage_size())
                      if isinstance(obj, h5py.Dataset) else None)
        count = len(EventWindow(h5))
    groups: dict[str, int] = {}
    for key, size in per_dataset.items():
        groups[key.split("/")[0]] = groups.get(key.split("/")[0], 0) + size
    return {"file_bytes": path.stat().st_size, "group_bytes": groups, "dataset_bytes": per_dataset,
            "bytes_per_event": round(groups.get(EVENTS, 0) / max(count, 1), 3)}


def timed(function, repeats: int = 3) -> tuple[float, Any]:
    """Least CPU seconds of `repeats` calls (the codecs run on one thread, so this is one core's time, and
    it holds on a shared machine where wall time mostly measures the other jobs), and the last result."""
    best, result = float("inf"), None
    for _ in range(repeats):
        start = time.process_time()
        result = function()
        best = min(best, time.process_time() - start)
    return best, result


def read_times(path: Path, rng: np.random.Generator) -> dict[str, float]:
    """Full event decode, every annotation decoded, and the mean of random 1-ms windows (file open)."""
    with h5py.File(path, "r") as h5:
        window = EventWindow(h5)
        full, events = timed(lambda: window.read(0, len(window)))
        frames = {key: timed(lambda key=key: read_frames(h5[f"{FRAMES}/{key}"]), 1)[0] for key in h5[FRAMES]}
        end = int(events["t"][-1]) if len(events) else 0
        starts = rng.integers(0, max(end - 1000, 1), WINDOWS)
        start = time.process_time()
        for t0 in starts:
            window.events(int(t0), int(t0) + 1000)
        per_window = (time.process_time() - start) / WINDOWS
    return {"events_decode_cpu_s": round(full, 4), "frames_decode_cpu_s": round(sum(frames.values()), 4),
            "window_1ms_cpu_ms": round(per_window * 1000, 4)}


def evt3_figures(events: np.ndarray, folder: Path, width: int, height: int) -> dict[str, Any]:
    """The same events as EVT 3.0 written by faery and read back by evt3 (packages independent of this one,
    test dependencies: left out when missing)."""
    try:
        import evt3
        import faery
    except ImportError:
        return {"skipped": "faery or evt3 is not installed (pip install -r requirements.lock)"}
    theirs = np.empty(len(events), dtype=faery.EVENTS_DTYPE)
    theirs["t"], theirs["x"], theirs["y"] = events["t"], events["x"], events["y"]
    theirs["p"] = events["p"] > 0
    path = folder / "events.raw"
    stream = faery.events_stream_from_array(theirs, dimensions=(width, height))
    encode, _ = timed(lambda: stream.to_file(path, zero_t0=False), 1)
    decode, back = timed(lambda: evt3.decode_file(str(path)), 1)
    same = all(np.array_equal(np.asarray(got).astype(np.int64), events[name].astype(np.int64))
               for name, got in (("t", back.timestamp), ("x", back.x), ("y", back.y)))
    return {"writer": f"faery {faery.__version__}", "bytes_per_event": round(path.stat().st_size / len(events), 3),
            "encode_cpu_s": round(encode, 4), "decode_cpu_s": round(decode, 4), "lossless": bool(same)}


def paper_stand_in(events: np.ndarray, width: int, height: int, count: int) -> tuple[np.ndarray, np.ndarray]:
    """About `count` events on a 4x-wider, 4x-taller sensor: 4x4 tiles of `events`, each shifted cyclically
    in time by its own offset, repeated in time until the count is reached; sorted by (t, pixel)."""
    end = int(events["t"][-1]) + 1
    tiles = []
    repeats = max(1, int(np.ceil(count / (16 * len(events)))))
    for r in range(repeats):
        for i in range(16):
            tile = events.copy()
            tile["t"] = (tile["t"] + (i * end) // 16) % end + r * end
            tile["x"] += (i % 4) * width
            tile["y"] += (i // 4) * height
            tiles.append(tile)
    stream = np.concatenate(tiles)
    stream = stream[np.lexsort((stream["y"].astype(np.int64) * 4 * width + stream["x"], stream["t"]))][:count]
    ms = np.arange(int(stream["t"][-1]) // 1000 + 1) * 1000
    return stream, np.searchsorted(stream["t"], ms).astype(MS_TO_IDX.dtype)


def paper_decode(events: np.ndarray, width: int, height: int, folder: Path) -> dict[str, Any]:
    """Encode and full-decode seconds, bytes per event and the mean random 1-ms window of a paper-size
    stand-in stream: format 1's columns and each block layout (formats 2-3's, format 4's) side by side."""
    stream, ms_to_idx = paper_stand_in(events, width, height, PAPER["num_events"])
    out: dict[str, Any] = {"stand_in_events": len(stream)}
    starts = np.random.default_rng(0).integers(0, max(int(stream["t"][-1]) - 1000, 1), WINDOWS)
    for name, layout in (("format1", None), *LAYOUTS.items()):
        path = folder / f"paper_{name}.h5"
        with h5py.File(path, "w") as h5:
            start = time.process_time()
            if layout is None:
                with EventWriter(h5, compression_level=1) as writer:
                    writer.append(stream)
            else:
                write_block_events(h5, stream, ms_to_idx, 4 * width, layout, **event_storage(5))
            encode = time.process_time() - start
        with h5py.File(path, "r") as h5:
            window = EventWindow(h5)
            decode, back = timed(lambda: window.read(0, len(window)), 2)
            window = EventWindow(h5)  # nothing decoded yet
            start = time.process_time()
            for t0 in starts:
                window.events(int(t0), int(t0) + 1000)
            per_window = (time.process_time() - start) / WINDOWS
        out[name] = {"encode_cpu_s": round(encode, 3), "decode_cpu_s": round(decode, 3),
                     "window_1ms_cpu_ms": round(per_window * 1000, 4),
                     "bytes_per_event": round(sizes(path)["bytes_per_event"], 3),
                     "lossless": bool(np.array_equal(back, stream))}
    return out


def loader_rate(path: Path, folder: Path, frames: int) -> float:
    """Items per CPU second of EventKubricDataset through a DataLoader with 2 workers, on this one file."""
    from eventkubric.bench.loader import throughput
    from eventkubric.loader.dataset import EventKubricDataset

    root = folder / f"loader_{path.stem}"
    (root / "samples").mkdir(parents=True)
    (root / "splits").mkdir()
    os.link(path, root / "samples" / "sample_000000.h5")
    (root / "splits" / "train.txt").write_text("0\n" * 12)
    dataset = EventKubricDataset(root, "train", num_steps=min(8, frames - 1), num_events=20_000, num_bins=10)
    return round(throughput(dataset, 2, 2)[1], 3)


def resimulation(path: Path) -> dict[str, Any]:
    """Events simulated again from the stored frames (decoded) against the sample's own events: the
    upsampler reads radiance and, for `exact`, the flows and depth, so format 2's quantised flows move
    crossing times a little; format 1 reproduces the events bit for bit."""
    import json

    from eventkubric.bench.events_in_memory import EventsInMemory
    from eventkubric.config.runtime import split_runtime
    from eventkubric.config.settings import config_from_dict
    from eventkubric.contract.codecs import decoded_frames
    from eventkubric.generate.chain import Upsample, generator

    with h5py.File(path, "r") as h5:
        cfg = config_from_dict(split_runtime(json.loads(h5.attrs[ATTR.config]))[0])
        seed, index = int(h5.attrs[ATTR.seed]), int(h5.attrs[ATTR.index])
        stream = Upsample().run(decoded_frames(h5[FRAMES]), cfg, generator("upsample", seed, index))
        again = EventsInMemory("cpu").run(stream, cfg, generator("events", seed, index))[0]
        stored = EventWindow(h5).read(0, len(EventWindow(h5)))
    out: dict[str, Any] = {"interpolator": cfg.upsample.interpolator, "identical": bool(np.array_equal(again, stored)),
                           "events_stored": len(stored), "events_resimulated": len(again)}
    if not out["identical"]:
        key = lambda e: e["y"].astype(np.int64) * cfg.render.width + e["x"]  # noqa: E731
        a, b = np.lexsort((stored["t"], key(stored))), np.lexsort((again["t"], key(again)))
        counts_a, counts_b = (np.bincount(key(e), minlength=cfg.render.width * cfg.render.height)
                              for e in (stored, again))
        same_a, same_b = (counts_a == counts_b)[key(stored)[a]], (counts_a == counts_b)[key(again)[b]]
        shift = np.abs(stored["t"][a][same_a] - again["t"][b][same_b])
        out["share_on_pixels_with_equal_counts"] = round(float(same_a.mean()), 4) if len(same_a) else 0.0
        if len(shift):
            out.update(time_shift_us_median=float(np.median(shift)), time_shift_us_p99=float(np.percentile(shift, 99)))
    return out


def project(measured: dict[str, Any], shape: dict[str, int]) -> dict[str, float]:
    """Paper-size MB per frames/* dataset (bytes per pixel-frame scaled) and for the events (bytes/event)."""
    pixel_frames = shape["width"] * shape["height"] * shape["num_frames"]
    paper_pixel_frames = PAPER["width"] * PAPER["height"] * PAPER["num_frames"]
    mb = {key: size * paper_pixel_frames / pixel_frames / 1e6 for key, size in measured["dataset_bytes"].items()
          if key.startswith(f"{FRAMES}/") and key != f"{FRAMES}/timestamps"}
    mb[EVENTS] = measured["bytes_per_event"] * PAPER["num_events"] / 1e6
    mb["tracks"] = measured["group_bytes"].get("tracks", 0) * (2048 * 96) / max(shape["tracks"], 1) / 1e6
    out = {key: round(value, 2) for key, value in mb.items()}
    out["total_every_annotation"] = round(sum(mb.values()), 1)
    out["total_tracker_profile"] = round(mb[EVENTS] + mb["tracks"] + mb.get(f"{FRAMES}/rgb", 0), 1)
    return out


def run_benchmark(quick: bool = False) -> dict[str, Any]:
    """Format 1 against format 2 (and EVT3) on one real sample, with the paper-size projection."""
    rng = np.random.default_rng(0)
    with tempfile.TemporaryDirectory(prefix="ek-bench-storage-") as tmp:
        folder = Path(tmp)
        sample, attrs_file = make_sample(folder, quick)
        v1, v2 = folder / "format1.h5", folder / "format2.h5"
        with h5py.File(sample, "r") as h5, h5py.File(attrs_file, "r") as sample_attrs:
            v1_encode = write_format1(h5, dict(sample_attrs.attrs), v1)
            window = EventWindow(h5)
            events = window.read(0, len(window))
            source_version = int(h5.attrs.get(ATTR.format_version, 1))  # a work file holds format 1
            shape = {"width": int(h5.attrs[ATTR.width]), "height": int(h5.attrs[ATTR.height]),
                     "num_frames": int(h5.attrs[ATTR.num_frames]), "num_events": len(events),
                     "tracks": int(np.prod(h5["tracks/visible"].shape))}
        with h5py.File(v1, "r") as h5:
            v2_encode, _ = timed(lambda: pack(h5, v2, [], {}), 1)
        with h5py.File(v2, "r") as h5:
            assert np.array_equal(EventWindow(h5).read(0, len(events)), events), "format 2 is not lossless"
        layouts = {}
        for name, path in (("format1", v1), ("format2", v2)):
            layouts[name] = {**sizes(path), **read_times(path, rng)}
        for name, path in (("format1", v1), ("format2", v2)):
            layouts[name]["loader_items_per_cpu_s_2workers"] = loader_rate(path, folder, shape["num_frames"])
            layouts[name]["resimulated_events"] = resimulation(path)
        layouts["format1"]["events_encode_cpu_s"] = round(v1_encode, 4)
        layouts["format2"]["pack_encode_cpu_s"] = round(v2_encode, 4)  # every annotation and the events
        result = {"sample": shape, "source_format_version": source_version,
                  "note": None if source_version == 1 else "the sample is format 2: its format 1 copy holds the "
                  "decoded (quantised) flows and depth, so only the events, rgb, radiance, normals and object "
                  "coordinates compare as in a real format 1 sample", **layouts,
                  "evt3_faery": evt3_figures(events, folder, shape["width"], shape["height"]),
                  "paper_projection_mb": {name: project(layouts[name], shape) for name in layouts},
                  "paper_decode_stand_in": None if quick else paper_decode(events, shape["width"],
                                                                           shape["height"], folder)}
    result["quick"] = quick
    return result
