"""`eventkubric import FILE OUT`: real recordings (tests/dataset/data/real, permissive licences) become
events-only samples whose every event is the independent reader's (`aedat` for AEDAT 4, `evt3` for
EVT 3.0), and which validate, preview, stats, export and the loader read like generated samples."""

from __future__ import annotations

import json
import sqlite3
from pathlib import Path

import numpy as np
import pytest

from eventkubric.cli import main
from eventkubric.contract.conventions import EVENT_DTYPE
from eventkubric.contract.event_window import read_events
from eventkubric.contract.sample_file import open_sample
from eventkubric.dataset.evt3_decode import TIME_HIGH, TIME_LOW, decode_evt3
from eventkubric.dataset.import_formats import read_header
from eventkubric.dataset.ros_bags import event_packet
from eventkubric.dataset.import_recording import contract_order

REAL = Path(__file__).parent / "data" / "real"
AEDAT4, EVT3_RAW, ROS2_DB3 = REAL / "evl_sample.aedat4", REAL / "imx636_class.raw", REAL / "ros2_vga_evt3.db3"


def aedat_reader(path: Path) -> tuple[np.ndarray, tuple[int, int]]:
    import aedat

    decoder = aedat.Decoder(str(path))
    stream = next(s for s in decoder.id_to_stream().values() if s["type"] == "events")
    theirs = np.concatenate([packet["events"] for packet in decoder if "events" in packet])
    return as_events(theirs["t"], theirs["x"], theirs["y"], theirs["on"]), (stream["width"], stream["height"])


def evt3_reader(path: Path) -> tuple[np.ndarray, tuple[int, int]]:
    import evt3

    theirs = evt3.decode_file(str(path))
    return as_events(theirs.t, theirs.x, theirs.y, theirs.p), tuple(theirs.sensor_size)


def db3_via_evt3(path: Path, tmp_path: Path) -> tuple[np.ndarray, tuple[int, int]]:
    """The bag's packets concatenated into a raw file for the evt3 package to decode."""
    with sqlite3.connect(path) as db:
        packets = [event_packet(data) for (data,) in db.execute("SELECT data FROM messages ORDER BY timestamp")]
    raw = tmp_path / "payloads.raw"
    raw.write_bytes(b"% evt 3.0\n% geometry 640x480\n% end\n" + b"".join(p.payload for p in packets))
    return evt3_reader(raw)[0], packets[0].size


def as_events(t, x, y, p) -> np.ndarray:
    events = np.empty(len(t), EVENT_DTYPE)
    events["t"], events["x"], events["y"] = np.asarray(t).astype(np.int64), x, y
    events["p"] = np.where(np.asarray(p) > 0, 1, -1)
    return events


def import_cli(source: Path, out: Path, *extra: str) -> int:
    return main(["import", str(source), str(out), *extra])


@pytest.mark.parametrize("fixture", ["aedat4", "evt3", "ros2"])
def test_import_round_trips_every_event_of_a_real_recording(tmp_path, fixture, capsys):
    source = {"aedat4": AEDAT4, "evt3": EVT3_RAW, "ros2": ROS2_DB3}[fixture]
    reference, size = {"aedat4": lambda: aedat_reader(AEDAT4), "evt3": lambda: evt3_reader(EVT3_RAW),
                       "ros2": lambda: db3_via_evt3(ROS2_DB3, tmp_path)}[fixture]()
    out = tmp_path / "rec.h5"
    assert import_cli(source, out) == 0
    assert f"imported {len(reference)} events" in capsys.readouterr().out
    origin = int(reference["t"].min())
    reference["t"] -= origin
    ours = read_events(out)
    assert ours.dtype == EVENT_DTYPE and len(ours) == len(reference) > 5000
    assert np.array_equal(ours, contract_order(reference, size[0]))
    with open_sample(out) as h5:
        assert (int(h5.attrs["width"]), int(h5.attrs["height"])) == tuple(size)
        assert int(h5.attrs["time_origin_us"]) == origin and h5.attrs["kind"] == "recording"
        source_attr = json.loads(h5.attrs["source"])
        assert {"frames", "tracks", "camera", "objects"}.isdisjoint(h5)
    assert source_attr["file"] == source.name and len(source_attr["sha256"]) == 64
    assert main(["validate", str(out)]) == 0


def test_the_evt3_decoder_matches_the_evt3_package_in_stream_order_whatever_its_chunks():
    raw = EVT3_RAW.read_bytes()
    words = np.frombuffer(raw[read_header(raw)[1]:], "<u2")
    events, unclocked = decode_evt3(words)
    assert np.array_equal(events, evt3_reader(EVT3_RAW)[0]) and unclocked == 0
    assert np.array_equal(decode_evt3(words, chunk=4096)[0], events)  # state carried from chunk to chunk
    head = decode_evt3(words[:3000])[0]
    for chunk in (1, 7):  # ... across every kind of word
        assert np.array_equal(decode_evt3(words[:3000], chunk)[0], head)


def words(*pairs: tuple[int, int]) -> np.ndarray:
    return np.array([(kind << 12) | value for kind, value in pairs], dtype="<u2")


def test_evt3_times_follow_the_definition_through_repeats_back_steps_and_the_24_bit_wrap():
    high, low, y, x = TIME_HIGH, TIME_LOW, 0x0, 0x2
    stream = words((x, 9), (high, 0xFFF), (low, 0xFF0), (y, 3), (x, 1 | 1 << 11),
                   (high, 0xFFF), (low, 0xFFB), (low, 0xFF5), (x, 2),  # TIME_HIGH repeated, TIME_LOW back 6 us
                   (0x3, 100 | 1 << 11), (0x4, 0b101), (0x5, 0b1),  # vectors: base 100, 12 then 8 pixels
                   (high, 0x000), (low, 0x003), (x, 4))  # the 24-bit time wraps
    events, unclocked = decode_evt3(stream)
    assert unclocked == 1  # the ADDR_X before any time
    assert np.array_equal(decode_evt3(stream, chunk=2)[0], events)
    loop = 1 << 24
    assert events["t"].tolist() == [loop - 16, loop - 11, loop - 11, loop - 11, loop - 11, loop + 3]
    assert events["x"].tolist() == [1, 2, 100, 102, 112, 4] and set(events["y"]) == {3}
    assert events["p"].tolist() == [1, -1, 1, 1, 1, -1]


def evt2_words(events: np.ndarray) -> np.ndarray:
    """EVT 2.0 (32-bit words) of events sorted by t, from the format's definition."""
    out = []
    high = -1
    for t, x, y, p in zip(events["t"], events["x"], events["y"], events["p"]):
        if t >> 6 != high:
            high = int(t) >> 6
            out.append((0x8 << 28) | high)
        out.append(((1 if p > 0 else 0) << 28) | ((int(t) & 0x3F) << 22) | (int(x) << 11) | int(y))
    return np.array(out, dtype="<u4")


def known_events(width: int = 640, height: int = 480) -> np.ndarray:
    rng = np.random.default_rng(0)
    t = np.sort(rng.integers(5_000, 2_000_000, 3000))
    return as_events(t, rng.integers(0, width, 3000), rng.integers(0, height, 3000), rng.integers(0, 2, 3000))


@pytest.mark.parametrize("kind", ["evt2", "text", "dsec"])
def test_evt2_text_and_dsec_imports_keep_every_event(tmp_path, kind):
    events = known_events()
    source = tmp_path / {"evt2": "rec.raw", "text": "events.txt", "dsec": "events.h5"}[kind]
    if kind == "evt2":
        source.write_bytes(b"% plugin_name hal_plugin_gen3_fx3\n% evt 2.0\n" + evt2_words(events).tobytes())
    elif kind == "text":  # seconds with a decimal point, as RPG/ECD write them
        source.write_text("".join(f"{t / 1e6:.6f} {x} {y} {int(p > 0)}\n" for x, y, t, p in events))
    else:  # DSEC as our own export writes it, then read back
        imported = tmp_path / "first.raw"
        imported.write_bytes(b"% evt 2.0\n% geometry 640x480\n" + evt2_words(events).tobytes())
        assert import_cli(imported, tmp_path / "first.h5") == 0
        assert main(["export", str(tmp_path / "first.h5"), str(tmp_path / "dsec"), "--format", "dsec"]) == 0
        source = tmp_path / "dsec" / "first.h5"
    size = () if kind == "evt2" else ("--size", "640x480")
    assert import_cli(source, tmp_path / "out.h5", *size) == 0
    expected = events.copy()
    expected["t"] -= events["t"].min()
    assert np.array_equal(read_events(tmp_path / "out.h5"), contract_order(expected, 640))
    with open_sample(tmp_path / "out.h5") as h5:
        assert (h5.attrs["width"], h5.attrs["height"]) == (640, 480)


def test_an_imported_folder_is_read_like_a_generated_dataset(tmp_path, capsys):
    from eventkubric.loader import EventKubricDataset

    root = tmp_path / "real"
    assert import_cli(AEDAT4, root) == 0 and import_cli(ROS2_DB3, root) == 0
    assert main(["validate", str(root)]) == 0
    assert main(["stats", str(root), "--sheet-samples", "2"]) == 0
    assert "samples: 2" in capsys.readouterr().out and (root / "stats" / "contact_sheet.png").is_file()
    assert main(["preview", str(root / "samples" / "sample_000000.h5"), "--out", str(tmp_path / "p.gif")]) == 0
    assert main(["export", str(root), str(tmp_path / "evt3"), "--format", "evt3"]) == 0
    back, _ = evt3_reader(tmp_path / "evt3" / "sample_000001.raw")
    assert np.array_equal(back, read_events(root / "samples" / "sample_000001.h5"))
    items = EventKubricDataset(root, "test", num_steps=4, num_events=2000, traj_per_sample=8, protocol="etap",
                               start_frame=1, frame_stride=2)
    for item in items:
        assert item["representations"].abs().sum() > 0 and item["track_mask"].sum() == 0
        assert item["timestamps"].tolist() == [round(k * 1e6 / 47.5) for k in (1, 3, 5, 7)]


def truncated(tmp_path: Path, name: str) -> Path:
    damaged = {"half.aedat4": AEDAT4.read_bytes()[:200_000], "odd.raw": EVT3_RAW.read_bytes()[:100_001],
               "noheader.raw": EVT3_RAW.read_bytes()[200:100_200], "cut.db3": ROS2_DB3.read_bytes()[:60_000],
               "cut.mcap": (REAL / "davis346_libcaer_cmp.mcap").read_bytes()[:100_000],
               "bad.txt": b"0.1 3 4 1\n0.2 5\n", "unknown.xyz": b"1"}
    (tmp_path / name).write_bytes(damaged[name])
    return tmp_path / name


@pytest.mark.parametrize("name, message", [
    ("half.aedat4", "truncated or damaged"), ("odd.raw", "half a 16-bit word"),
    ("noheader.raw", "names no EVT version"), ("cut.db3", "truncated or damaged"), ("cut.mcap", "truncated"),
    ("bad.txt", "line 2"), ("unknown.xyz", "unknown recording format"), ("missing.aedat4", "no such file")])
def test_bad_or_truncated_recordings_are_refused_with_one_line_and_nothing_written(tmp_path, capsys, name, message):
    source = tmp_path / name if name.startswith("missing") else truncated(tmp_path, name)
    assert import_cli(source, tmp_path / "out.h5") == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and message in err, err
    assert list(tmp_path.iterdir()) == ([source] if source.exists() else [])


def test_validate_fails_a_recording_that_lost_its_source_or_gained_frames(tmp_path, capsys):
    import h5py

    for damage, message in (("source", "attr 'source' is not the JSON object"),
                            ("frames", "datasets ['frames/rgb'] are not in the contract")):
        path = tmp_path / f"{damage}.h5"
        assert import_cli(AEDAT4, path) == 0
        with h5py.File(path, "a") as h5:
            if damage == "source":
                h5.attrs["source"] = "{}"
            else:
                h5.create_dataset("frames/rgb", data=np.zeros((1, 260, 346, 3), np.uint8))
        capsys.readouterr()
        assert main(["validate", str(path)]) == 1
        assert message in capsys.readouterr().out


def test_a_generated_dataset_is_never_written_into(synthetic_dataset, capsys):
    before = {p: p.read_bytes() for p in synthetic_dataset.rglob("*") if p.is_file()}
    assert import_cli(AEDAT4, synthetic_dataset) == 2
    assert "holds a generated dataset" in capsys.readouterr().err
    assert {p: p.read_bytes() for p in synthetic_dataset.rglob("*") if p.is_file()} == before


def test_events_outside_the_stated_size_are_refused(tmp_path, capsys):
    assert import_cli(AEDAT4, tmp_path / "out.h5", "--size", "100x100") == 2
    assert "outside the 100x100 sensor (--size)" in capsys.readouterr().err and not (tmp_path / "out.h5").exists()
