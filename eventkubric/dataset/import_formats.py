"""Readers of real event recordings for `eventkubric import`: each returns a `Recording`, the CD events in
the file's order with the sensor's own times (µs), the sensor size and where each fact came from.

Which reader reads what, and why:
- `.raw` EVT 3.0: our decoder of the format's definition (`evt3_decode`; see there why neither `evt3`
  nor `faery` is used); EVT 2.0 / 2.1: `faery`, which matches the definition event by event on a real
  Gen3 file. The version comes from the header ("% evt 3.0", "% format EVT3;..."), never guessed: a raw
  file without one is refused (faery would decode noise as events).
- `.aedat4` (iniVation DV), `.dat` (Prophesee DAT), `.es` (Event Stream): `faery`.
- `.db3` / `.mcap` (ROS 2 bags): `event_camera_msgs/msg/EventPacket` messages of the ros-event-camera
  drivers, `evt3` (Prophesee), `libcaer` or `libcaer_cmp` (iniVation) encoded (`ros_bags`).
- `.h5` / `.hdf5` DSEC: `events/{x, y, t, p}` (t in µs after the root's `t_offset`).
- `.txt` / `.csv`: one event a line "t x y p" (the RPG / ECD / EDS text layout; t in seconds when it has
  a decimal point, else µs; p 0/1 or -1/1).
Sensor size: the file's own (AEDAT4 stream, EVT header geometry/format, ROS message), else the sensor
generation the header names, else `--size`; a file whose events fall outside that size is refused.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import h5py
import numpy as np

from eventkubric.contract.conventions import EVENT_DTYPE
from eventkubric.contract.sample_file import one_line
from eventkubric.dataset.evt3_decode import decode_evt3
from eventkubric.dataset.ros_bags import read_ros2_bag
from eventkubric.errors import InputError

# Prophesee sensor generations named by EVT headers (plugin_name, sensor_generation) -> (width, height)
SENSOR_SIZES = {"gen3": (640, 480), "gen31": (640, 480), "gen4": (1280, 720), "gen41": (1280, 720),
                "imx636": (1280, 720), "genx320": (320, 320)}


@dataclass
class Recording:
    """Events of a real recording (EVENT_DTYPE, sensor times in µs, file order) and where they came from."""

    events: np.ndarray
    width: int
    height: int
    format: str
    reader: str
    header: dict[str, Any] = field(default_factory=dict)
    size_from: str = "file"


def read_header(raw: bytes) -> tuple[dict[str, str], int]:
    """The '% key value' lines at the start of a Prophesee file, and where the data starts."""
    header, pos = {}, 0
    while raw[pos:pos + 1] == b"%":
        end = raw.find(b"\n", pos)
        if end < 0:
            raise InputError("the header never ends (no newline after a '%' line); the file is truncated")
        line = raw[pos + 1:end].decode("ascii", "replace").strip()
        key, _, value = line.partition(" ")
        if key and key != "end":
            header[key.lower()] = value.strip()
        pos = end + 1
    return header, pos


def evt_version(header: dict[str, str]) -> str:
    """'evt3', 'evt2' or 'evt21' from an EVT header; InputError when it names none."""
    text = (header.get("evt", "") + " " + header.get("format", "")).lower()
    for version, pattern in (("evt3", r"\b3\.0\b|evt3"), ("evt21", r"\b2\.1\b|evt21"), ("evt2", r"\b2\.0\b|evt2")):
        if re.search(pattern, text):
            return version
    raise InputError("the header names no EVT version ('% evt 3.0' or '% format EVT3'); this is not a raw "
                     "EVT recording, or its header was cut off")


def header_size(header: dict[str, str]) -> tuple[tuple[int, int] | None, str]:
    """(width, height) stated by an EVT/DAT header, or of the sensor generation it names."""
    geometry = re.match(r"(\d+)x(\d+)", header.get("geometry", ""))
    if geometry:
        return (int(geometry[1]), int(geometry[2])), "header geometry"
    fmt = dict(re.findall(r"(width|height)=(\d+)", header.get("format", "")))
    if len(fmt) == 2:
        return (int(fmt["width"]), int(fmt["height"])), "header format"
    generation = header.get("sensor_generation", "").replace(".", "")
    names = (f"gen{generation}" if generation else "", header.get("plugin_name", ""))
    for name, size in sorted(SENSOR_SIZES.items(), key=lambda item: -len(item[0])):
        if any(re.search(rf"(^|[^a-z0-9]){name}([^0-9]|$)", text.lower()) for text in names if text):
            return size, f"sensor generation {name} named by the header"
    return None, ""


def _faery_events(path: Path, **options: Any) -> tuple[np.ndarray, tuple[int, int]]:
    """Events and dimensions read by faery, as EVENT_DTYPE."""
    try:
        import faery
    except ImportError as exc:
        raise InputError("reading this format needs the faery package: pip install faery") from exc
    try:
        stream = faery.events_stream_from_file(path, **options)
        chunks = list(stream)
        dimensions = tuple(stream.dimensions())
    except Exception as exc:  # faery raises RuntimeError and others on damaged files
        raise InputError(f"faery {faery.__version__} cannot read it ({one_line(exc)}); the file is truncated "
                         "or damaged") from None
    theirs = np.concatenate(chunks) if chunks else np.zeros(0, faery.EVENTS_DTYPE)
    events = np.empty(len(theirs), EVENT_DTYPE)
    events["x"], events["y"], events["t"] = theirs["x"], theirs["y"], theirs["t"]
    events["p"] = np.where(theirs["p"], 1, -1)
    return events, dimensions


def faery_version() -> str:
    import faery

    return f"faery {faery.__version__}"


def read_raw(path: Path) -> Recording:
    raw = path.read_bytes()
    header, start = read_header(raw)
    version = evt_version(header)
    size, size_from = header_size(header)
    if version == "evt3":
        body = raw[start:]
        if len(body) % 2:
            raise InputError(f"the EVT 3.0 data ends in half a 16-bit word ({len(body)} bytes); the file is "
                             "truncated")
        events, unclocked = decode_evt3(np.frombuffer(body, "<u2"))
        header["events_before_first_time"] = unclocked
        reader = "eventkubric evt3_decode (the EVT 3.0 definition)"
    else:
        if (len(raw) - start) % 4:
            raise InputError(f"the EVT 2 data ends in part of a 32-bit word ({len(raw) - start} bytes); the "
                             "file is truncated")
        events, _ = _faery_events(path, version_fallback={"evt2": "evt2", "evt21": "evt2.1"}[version])
        reader = faery_version()
    return Recording(events, *(size or (0, 0)), version, reader, header, size_from or "events")


def read_faery(kind: str) -> Callable[[Path], Recording]:
    def read(path: Path) -> Recording:
        events, dimensions = _faery_events(path)
        header: dict[str, str] = {}
        size_from = "file"
        if kind == "dat":
            header, _ = read_header(path.read_bytes()[:1 << 16])
            size, size_from = header_size(header)
            dimensions = size or (0, 0)
        return Recording(events, *dimensions, kind, faery_version(), header, size_from or "events")
    return read


def read_ros2(path: Path) -> Recording:
    events, (width, height), header, reader = read_ros2_bag(path)
    return Recording(events, width, height, f"ros2-{header['encoding']}", reader, header, "ROS message")


def read_dsec(path: Path) -> Recording:
    try:
        with h5py.File(path, "r") as h5:
            group = h5["events"]
            events = np.empty(group["t"].shape[0], EVENT_DTYPE)
            for name in ("x", "y", "t"):
                events[name] = group[name][()]
            events["p"] = np.where(group["p"][()] > 0, 1, -1)
            offset = int(h5["t_offset"][()]) if "t_offset" in h5 else 0
    except (OSError, KeyError, ValueError) as exc:
        raise InputError(f"not a DSEC events file with events/{{x,y,t,p}} ({one_line(exc)})") from None
    events["t"] += offset
    return Recording(events, 0, 0, "dsec", "h5py", {"t_offset": offset}, "events")


def read_text(path: Path) -> Recording:
    rows = []
    for number, line in enumerate(path.read_text(errors="replace").splitlines(), start=1):
        fields = line.replace(",", " ").split()
        if not fields or line.lstrip().startswith("#") or (number == 1 and not fields[0][0].isdigit()):
            continue
        if len(fields) < 4:
            raise InputError(f"line {number}: '{line.strip()[:40]}' is not 't x y p'; the file is truncated "
                             "or not an event text file")
        rows.append(fields[:4])
    table = np.array(rows, dtype=object).reshape(-1, 4)
    seconds = any("." in value for value in table[:, 0])
    try:
        t = np.array(table[:, 0], dtype=np.float64 if seconds else np.int64)
        x, y, p = (np.array(table[:, k], dtype=np.int64) for k in (1, 2, 3))
    except ValueError as exc:
        raise InputError(f"a line is not four numbers 't x y p' ({exc})") from None
    events = np.empty(len(t), EVENT_DTYPE)
    events["t"] = np.round(t * 1e6).astype(np.int64) if seconds else t
    events["x"], events["y"], events["p"] = x, y, np.where(p > 0, 1, -1)
    return Recording(events, 0, 0, "text", "eventkubric (t x y p lines)", {"time_units": "s" if seconds else "us"},
                     "events")


READERS: dict[str, Callable[[Path], Recording]] = {
    ".raw": read_raw, ".aedat4": read_faery("aedat4"), ".dat": read_faery("dat"), ".es": read_faery("es"),
    ".db3": read_ros2, ".mcap": read_ros2, ".h5": read_dsec, ".hdf5": read_dsec, ".txt": read_text, ".csv": read_text,
}


def read_recording(path: Path, size: tuple[int, int] | None = None) -> Recording:
    """The recording at `path` by its suffix; `size` (width, height) overrides what the file says."""
    reader = READERS.get(path.suffix.lower())
    if reader is None:
        raise InputError(f"{path}: unknown recording format '{path.suffix}'; known: {', '.join(READERS)}")
    if not path.is_file():
        raise InputError(f"{path}: no such file")
    try:
        recording = reader(path)
    except InputError as exc:
        raise InputError(f"{path}: {exc}") from None
    if size is not None:
        recording.width, recording.height, recording.size_from = *size, "--size"
    events = recording.events
    if not recording.width:
        if not len(events):
            raise InputError(f"{path}: the file says no sensor size and holds no events; pass --size WxH")
        recording.width, recording.height = int(events["x"].max()) + 1, int(events["y"].max()) + 1
        recording.size_from = "largest event coordinates (pass --size WxH for the sensor's)"
    if len(events) and (events["x"].max() >= recording.width or events["y"].max() >= recording.height):
        raise InputError(f"{path}: events reach x={events['x'].max()}, y={events['y'].max()}, outside the "
                         f"{recording.width}x{recording.height} sensor ({recording.size_from}); pass --size WxH")
    return recording
