"""Checks of one sample file against the contract (eventkubric.contract.schema): structure (attrs, groups,
dtypes, shapes) and content.

Content checks read every dataset in bounded pieces (frame by frame, event chunks), so a corrupted chunk
is found and a paper-size sample never has to fit in memory.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import h5py
import numpy as np

from eventkubric.contract.codecs import encoding_attrs, encoding_of, read_frames
from eventkubric.contract.event_codec import layout_of_version
from eventkubric.contract.event_window import EventWindow
from eventkubric.contract.recording import frame_times, is_recording
from eventkubric.contract.sample_file import open_sample
from eventkubric.contract.schema import (ANNOTATIONS, ATTR, ATTRS, CAMERA_K, CAMERA_POSES, DEPTH, ENCODINGS_BY_VERSION,
                                         EVENTS, EVENTS_WIDTH_ATTR, FRAME_PASSES, FRAME_TIMESTAMPS, GROUPS, MS_TO_IDX,
                                         OBJECT_IS_DYNAMIC, OBJECT_POSES, RADIANCE, READABLE_VERSIONS, RECORDING_ATTRS,
                                         RGB, RGB_DERIVED, SEGMENTATION, TRACK_POINTS, TRACK_QUERIES, TRACK_SEGMENT,
                                         TRACK_VISIBLE, Encoding, dtype_matches, shape_problem, stored_fields)
from eventkubric.errors import SampleError

EVENT_CHUNK = 1 << 22
POSE_TOLERANCE = 1e-6
QUERY_TOLERANCE_PX = 0.05


@dataclass
class SampleReport:
    """What the validator found in one file; `ok` when `problems` is empty."""

    path: Path
    problems: list[str] = field(default_factory=list)
    split: str = ""
    frames: int = 0
    events: int = 0
    tracks: int = 0
    size_bytes: int = 0

    @property
    def ok(self) -> bool:
        return not self.problems


def _kept_annotations(h5: h5py.File, report: SampleReport) -> tuple[str, ...]:
    try:
        return tuple(json.loads(h5.attrs[ATTR.config])["output"]["annotations"])
    except (KeyError, TypeError, ValueError):
        report.problems.append("attr 'config' is not the JSON of a Config with output.annotations")
        return ANNOTATIONS


def _check_structure(h5: h5py.File, report: SampleReport) -> dict[str, int]:
    """Attrs, groups and datasets; a recording (contract.recording) holds only its attrs and events."""
    recording = is_recording(h5)
    for name in RECORDING_ATTRS if recording else ATTRS:
        if name not in h5.attrs:
            report.problems.append(f"attr '{name}' missing")
    for name in (EVENTS,) if recording else GROUPS:
        if name not in h5 or not isinstance(h5[name], h5py.Group):
            report.problems.append(f"group '{name}/' missing")
    sizes = {s: int(h5.attrs[a]) for s, a in (("T", "num_frames"), ("H", "height"), ("W", "width"))
             if a in h5.attrs}
    kept = () if recording else _kept_annotations(h5, report)
    version = int(h5.attrs.get(ATTR.format_version, 0))
    if version not in READABLE_VERSIONS:
        report.problems.append(f"format_version {version} is not one this validator knows {READABLE_VERSIONS}")
        return sizes
    fields = {key: spec for key, spec in stored_fields(version).items() if not recording or spec.group == EVENTS}
    for key, spec in fields.items():
        if key not in h5:
            if not spec.optional or spec.name in kept:
                report.problems.append(f"dataset '{key}' missing")
            continue
        data = h5[key]
        if not dtype_matches(data.dtype, spec.dtype):
            report.problems.append(f"'{key}' has dtype {data.dtype}, the contract says {spec.dtype}")
        problem = shape_problem(data.shape, spec.shape, sizes)
        if problem:
            report.problems.append(f"'{key}' {problem}")
        allowed = [encoding_attrs(e) for e in _encodings(h5, version, key)]
        if allowed:
            written = {name: data.attrs.get(name) for name in allowed[0]}
            if written not in allowed:
                report.problems.append(f"'{key}' encoding attrs {written}, the contract says "
                                       f"{' or '.join(map(str, allowed))}")
    if version > 1 and EVENTS in h5:
        events = h5[EVENTS].attrs
        expected = layout_of_version(version).encoding
        if encoding_of(h5[EVENTS]) != expected or events.get(EVENTS_WIDTH_ATTR) != sizes.get("W"):
            report.problems.append(f"events group attrs encoding={encoding_of(h5[EVENTS])!r} width="
                                   f"{events.get(EVENTS_WIDTH_ATTR)}, the contract says {expected!r} and the "
                                   f"image width {sizes.get('W')}")
    unknown = sorted(set(dataset_keys(h5)) - set(fields))
    if unknown:
        report.problems.append(f"datasets {unknown} are not in the contract (eventkubric.contract.schema)")
    return sizes


def _encodings(h5: h5py.File, version: int, key: str) -> list[Encoding]:
    """The encodings a dataset of a format `version` file may have: its schema encoding, and for rgb beside
    radiance in format 3 also the derived one."""
    encodings = ENCODINGS_BY_VERSION.get(version, {})
    allowed = [encodings[key]] if key in encodings else []
    if version >= 3 and key == RGB.key and RADIANCE.key in h5:
        allowed.append(RGB_DERIVED)
    return allowed


def dataset_keys(h5: h5py.File) -> list[str]:
    """Every dataset of the file as 'group/name'."""
    keys: list[str] = []
    h5.visititems(lambda name, obj: keys.append(name) if isinstance(obj, h5py.Dataset) else None)
    return keys


def _check_events(h5: h5py.File, sizes: dict[str, int], report: SampleReport) -> None:
    window = EventWindow(h5)
    count = len(window)
    report.events = count
    stamps = frame_times(h5)
    end_us = int(stamps[-1]) if len(stamps) else 0
    ms_to_idx = h5[MS_TO_IDX.key][:].astype(np.int64)
    expected = np.zeros(len(ms_to_idx), dtype=np.int64)
    thresholds = np.arange(len(ms_to_idx), dtype=np.int64) * 1000
    previous = None
    for start in range(0, count, EVENT_CHUNK):
        stop = min(count, start + EVENT_CHUNK)
        events = window.read(start, stop)
        tc = events["t"]
        if (np.diff(tc) < 0).any() or (previous is not None and tc[0] < previous):
            report.problems.append(f"events/t decreases within events {start}..{stop}")
            return
        previous = tc[-1]
        if tc[0] < 0 or tc[-1] > end_us:
            report.problems.append(f"events/t outside [0, {end_us}] us (last frame time)")
        xc, yc, pc = events["x"], events["y"], events["p"]
        if (xc >= sizes.get("W", 0)).any() or (yc >= sizes.get("H", 0)).any():
            report.problems.append("events outside the image (x >= width or y >= height)")
        if not np.isin(pc, (-1, 1)).all():
            report.problems.append("events/p holds values other than +1 and -1")
        expected += np.searchsorted(tc, thresholds, side="left")
    if count and len(ms_to_idx) < int(previous) // 1000 + 1:
        report.problems.append(f"events/ms_to_idx has {len(ms_to_idx)} entries, too few to reach the last "
                               f"event at {int(previous)} us")
    bad = np.flatnonzero(ms_to_idx != expected)
    if bad.size:
        report.problems.append(f"events/ms_to_idx[{bad[0]}] = {ms_to_idx[bad[0]]}, but the first event with "
                               f"t >= {bad[0] * 1000} us is {expected[bad[0]]}")


def _check_source(h5: h5py.File, report: SampleReport) -> None:
    """A recording's `source` attr: the JSON object that says which file and reader it came from."""
    try:
        source = json.loads(h5.attrs[ATTR.source])
    except (TypeError, ValueError):
        source = None
    if not isinstance(source, dict) or not {"file", "sha256", "format", "reader"} <= set(source):
        report.problems.append("attr 'source' is not the JSON object of file, sha256, format and reader")


def _check_frames(h5: h5py.File, sizes: dict[str, int], num_objects: int, report: SampleReport) -> None:
    fps = float(h5.attrs.get(ATTR.fps, 0) or 0)
    stamps = h5[FRAME_TIMESTAMPS.key][:]
    report.frames = len(stamps)
    if fps > 0 and np.abs(stamps - np.arange(len(stamps)) * 1e6 / fps).max(initial=0) > 1.0:
        report.problems.append(f"frames/timestamps are not k*1e6/fps us (fps {fps})")
    for spec in FRAME_PASSES:
        if spec.key not in h5:
            continue
        data = h5[spec.key]
        for k in range(data.shape[0]):
            frame = read_frames(data, k)
            if spec is RGB:
                continue
            if spec is SEGMENTATION:
                if frame.max(initial=0) > num_objects:
                    report.problems.append(f"{spec.key} frame {k} has ids above {num_objects} objects")
                    break
            elif spec is DEPTH:
                if np.isnan(frame).any() or (frame <= 0).any():
                    report.problems.append(f"{spec.key} frame {k} has NaN or non-positive distances")
                    break
            elif not np.isfinite(frame).all():
                report.problems.append(f"{spec.key} frame {k} has non-finite values")
                break


def _check_poses(h5: h5py.File, report: SampleReport) -> None:
    for key in (CAMERA_POSES.key, OBJECT_POSES.key):
        poses = h5[key][:]
        if not np.isfinite(poses).all() or (poses.size and np.abs(
                poses[..., 3, :] - np.array([0, 0, 0, 1])).max() > POSE_TOLERANCE):
            report.problems.append(f"'{key}' are not finite rigid 4x4 matrices (last row 0 0 0 1)")
    K = h5[CAMERA_K.key][:]
    if not np.isfinite(K).all() or not np.allclose(K[2], (0, 0, 1)) or K[0, 0] <= 0 or K[1, 1] <= 0:
        report.problems.append(f"'{CAMERA_K.key}' is not a pinhole intrinsic matrix")


def _check_tracks(h5: h5py.File, sizes: dict[str, int], num_objects: int, report: SampleReport) -> None:
    points = h5[TRACK_POINTS.key][:]
    visible = h5[TRACK_VISIBLE.key][:].astype(bool)
    queries = h5[TRACK_QUERIES.key][:]
    report.tracks = len(points)
    if not np.isfinite(points[visible]).all():
        report.problems.append("tracks/points are not finite where visible")
        return
    width, height = sizes.get("W", 0), sizes.get("H", 0)
    seen = points[visible]
    if seen.size and ((seen < -0.5).any() or (seen[:, 0] > width - 0.5).any()
                      or (seen[:, 1] > height - 0.5).any()):
        report.problems.append("tracks/points visible outside the image")
    segment = h5[TRACK_SEGMENT.key]
    if segment.shape[0] and segment[:].max() > num_objects:
        report.problems.append(f"tracks/segment names objects beyond the {num_objects} in objects/")
    if not len(queries):
        return
    frame = queries[:, 0]
    if not np.isfinite(queries).all() or (frame != np.round(frame)).any() or frame.min() < 0 \
            or frame.max() >= points.shape[1]:
        report.problems.append("tracks/queries frames are not integer frame numbers of the clip")
        return
    rows, cols = np.arange(len(queries)), frame.astype(int)
    if not visible[rows, cols].all():
        report.problems.append("a track is not visible at its own query frame")
    elif np.abs(points[rows, cols] - queries[:, 1:]).max() > QUERY_TOLERANCE_PX:
        report.problems.append("a track does not pass through its query point")


def check_sample(path: str | Path) -> SampleReport:
    """Every contract check on one sample file; problems are collected, not raised."""
    report = SampleReport(Path(path))
    try:
        report.size_bytes = report.path.stat().st_size
        with open_sample(report.path) as h5:
            report.split = str(h5.attrs.get(ATTR.split, ""))
            sizes = _check_structure(h5, report)
            if report.problems:
                return report
            if is_recording(h5):
                _check_source(h5, report)
                _check_events(h5, sizes, report)
                return report
            num_objects = h5[OBJECT_IS_DYNAMIC.key].shape[0]
            _check_frames(h5, sizes, num_objects, report)
            _check_events(h5, sizes, report)
            _check_tracks(h5, sizes, num_objects, report)
            _check_poses(h5, report)
    except SampleError as exc:
        report.problems.append(str(exc))
    except (OSError, KeyError, ValueError, RuntimeError) as exc:
        report.problems.append(f"unreadable data ({type(exc).__name__}: {str(exc).splitlines()[0]})")
    return report
