"""The sample file's codecs: events bit-identical through both block layouts (by index and by time, as
format 1 reads them), annotations within their stated error, format 3's left predictor lossless, rgb
derived from radiance exactly, and refusals that name the problem."""

import re

import h5py
import numpy as np
import pytest

from eventkubric.contract import h5io
from eventkubric.contract.codecs import encode, encoding_attrs, read_frames
from eventkubric.contract.conventions import EVENT_DTYPE
from eventkubric.contract.event_codec import MS_BLOCKS, PIXEL_RUNS, encode_events, write_block_events
from eventkubric.contract.event_window import EventWindow
from eventkubric.contract.conventions import srgb8
from eventkubric.contract.schema import BACKWARD_FLOW, DEPTH, ENCODINGS, FORWARD_FLOW, NORMALS, RADIANCE, RGB
from eventkubric.dataset.pack import pack
from eventkubric.errors import InputError, SampleError
from eventkubric.events import EventWriter
from tests.helpers.event_streams import esim_stream


def stream(rng, count, width, height, end_us):
    """Events sorted by (t, pixel), as ESIM emits them: ties, repeats of one pixel, empty milliseconds."""
    events = np.empty(count, EVENT_DTYPE)
    events["t"] = np.concatenate([rng.integers(0, end_us // 3, count // 2),
                                  rng.integers(2 * end_us // 3, end_us, count - count // 2)])
    events["x"], events["y"] = rng.integers(0, width, count), rng.integers(0, height, count)
    events["x"][:50], events["y"][:50], events["t"][:50] = 7, 3, 1234  # one pixel, one time, many events
    events["p"] = rng.choice(np.array([-1, 1], np.int8), count)
    order = np.lexsort((events["y"].astype(np.int64) * width + events["x"], events["t"]))
    return events[order]


def both_formats(tmp_path, events, width, layout=PIXEL_RUNS):
    ms_to_idx = np.searchsorted(events["t"], np.arange(int(events["t"][-1]) // 1000 + 2) * 1000)
    with h5py.File(tmp_path / "v1.h5", "w") as h5, EventWriter(h5, chunk_events=4096) as writer:
        writer.append(events)
        writer.close(int(len(ms_to_idx) * 1000 - 1))
    with h5py.File(tmp_path / "v2.h5", "w") as h5:
        write_block_events(h5, events, ms_to_idx, width, layout, **h5io.compression(5))
    return h5py.File(tmp_path / "v1.h5"), h5py.File(tmp_path / "v2.h5")


@pytest.mark.parametrize("layout", [MS_BLOCKS, PIXEL_RUNS], ids=lambda layout: layout.encoding)
@pytest.mark.parametrize("width, height", [(64, 48), (1280, 720)])
def test_block_events_read_back_bit_identical_by_index_and_time(tmp_path, width, height, layout):
    rng = np.random.default_rng(0)
    events = stream(rng, 20_000, width, height, 90_000)
    v1, v2 = both_formats(tmp_path, events, width, layout)
    old, new = EventWindow(v1), EventWindow(v2)
    assert len(new) == len(events) and np.array_equal(new.read(0, len(new)), events)
    assert "x" not in v2["events"] and v2["events/pixel_step"].dtype == np.uint32  # old readers refuse it
    for start in rng.integers(-500, 92_000, 300):
        stop = int(start + rng.integers(0, 2500))
        for side in ("left", "right"):
            assert new.index(int(start), side) == old.index(int(start), side)
        assert np.array_equal(new.events(int(start), stop), old.events(int(start), stop))
    for a in rng.integers(0, len(events), 100):
        b = int(a + rng.integers(0, 3000))
        assert np.array_equal(new.read(int(a), b), events[a:b])
        assert np.array_equal(new.column("t", int(a), b), events["t"][a:b])


def test_pixel_runs_store_a_passing_edge_in_fewer_bytes_than_millisecond_blocks(tmp_path):
    """Format 4's reason: an edge fires each pixel several times within a 32-ms block, and a repeat's gap
    and polarity cost less than a time and polarity of its own."""
    events = esim_stream(64, 48)
    ms_to_idx = np.searchsorted(events["t"], np.arange(int(events["t"][-1]) // 1000 + 1) * 1000)
    stored = {}
    for layout in (MS_BLOCKS, PIXEL_RUNS):
        with h5py.File(tmp_path / f"{layout.encoding}.h5", "w") as h5:
            group = write_block_events(h5, events, ms_to_idx, 64, layout, **h5io.compression(9))
            stored[layout] = sum(group[name].id.get_storage_size() for name in group)
        with h5py.File(tmp_path / f"{layout.encoding}.h5") as h5:
            assert np.array_equal(EventWindow(h5).read(0, len(events)), events)
    assert stored[PIXEL_RUNS] < 0.9 * stored[MS_BLOCKS], stored  # measured 1.34 against 1.56 bytes/event


def test_no_events_are_written_and_read_back_in_blocks(tmp_path):
    """A still scene makes no events: its blocks are empty streams, which read back as no events."""
    ms_to_idx = np.zeros(126, dtype=np.uint64)
    with h5py.File(tmp_path / "empty.h5", "w") as h5:
        write_block_events(h5, np.empty(0, EVENT_DTYPE), ms_to_idx, 64, **h5io.compression(5))
    with h5py.File(tmp_path / "empty.h5") as h5:
        window = EventWindow(h5)
        assert len(window) == 0 and window.events(0, 125_000).dtype == EVENT_DTYPE
        assert len(window.events(0, 125_000)) == 0 and window.index(60_000) == 0


def test_events_out_of_time_pixel_order_are_refused():
    events = np.zeros(3, EVENT_DTYPE)
    events["t"], events["x"], events["p"] = [5, 5, 9], [4, 2, 0], 1
    with pytest.raises(InputError, match=r"sorted by \(t, y\*width \+ x\)"):
        encode_events(events, np.array([0]), 8)
    events["x"] = [2, 4, 0]
    with pytest.raises(InputError, match="ms_to_idx does not match"):
        encode_events(events, np.array([0, 1]), 8)


def test_annotation_encodings_keep_their_stated_error(tmp_path):
    rng = np.random.default_rng(2)
    flow = rng.normal(0, 40, (3, 8, 9, 2)).astype(np.float32)
    depth = np.exp(rng.uniform(-3, 9, (3, 8, 9))).astype(np.float32)
    depth[0, 0, 0] = np.inf  # nothing hit
    with h5py.File(tmp_path / "a.h5", "w") as h5:
        for field, values in ((FORWARD_FLOW, flow), (BACKWARD_FLOW, -flow), (DEPTH, depth)):
            stored = h5.create_dataset(field.key, data=encode(field.key, values))
            stored.attrs.update(encoding_attrs(ENCODINGS[field.key]))
        assert np.abs(read_frames(h5[FORWARD_FLOW.key]) - flow).max() <= 1 / 128
        decoded = read_frames(h5[DEPTH.key], 0)
        assert decoded.dtype == np.float32 and np.isinf(decoded[0, 0])
        finite = np.isfinite(depth)
        error = np.abs(read_frames(h5[DEPTH.key])[finite] - depth[finite]) / depth[finite]
        assert error.max() <= 2 ** -11
        assert h5[FORWARD_FLOW.key].attrs["max_error"] == 1 / 128 and h5[DEPTH.key].attrs["error_units"] == "relative"
        h5[DEPTH.key].attrs["encoding"] = "log16"
        with pytest.raises(SampleError, match="encoding 'log16', which this reader does not know"):
            read_frames(h5[DEPTH.key])


def test_values_an_encoding_cannot_hold_are_refused():
    with pytest.raises(InputError, match="NaN or inf"):
        encode(FORWARD_FLOW.key, np.array([np.nan], np.float32))
    with pytest.raises(InputError, match="beyond float16"):
        encode(DEPTH.key, np.array([7e4], np.float32))
    with pytest.raises(InputError, match="beyond the encoding's range"):
        encode(FORWARD_FLOW.key, np.array([4e7], np.float32))


def test_left_predictor_round_trips_bit_exact_under_any_selection(tmp_path):
    rng = np.random.default_rng(3)
    normals = rng.normal(0, 1, (3, 6, 7, 3)).astype(np.float16)  # both signs, as normals have
    normals[1, 2, 3] = -0.0
    with h5py.File(tmp_path / "n.h5", "w") as h5:
        stored = h5.create_dataset(NORMALS.key, data=encode(NORMALS.key, normals))
        stored.attrs.update(encoding_attrs(ENCODINGS[NORMALS.key]))
        assert stored.dtype == np.uint16 and stored.attrs["encoding"] == "float16+left"
        for selection in ((), 1, (slice(0, 2), 2, slice(1, 5)), np.array([0, 2]), (Ellipsis, 0), (2, slice(None), 3)):
            got = read_frames(stored, selection)
            assert got.dtype == np.float16 and np.array_equal(got.view(np.uint16), normals[selection].view(np.uint16))


def test_rgb_is_derived_from_radiance_when_both_are_kept_and_stored_when_not(tmp_path):
    rng = np.random.default_rng(4)
    radiance = rng.exponential(0.3, (2, 5, 6, 3)).astype(np.float16)
    rgb = srgb8(radiance.astype(np.float32))
    own = rgb.copy()
    own[0, 0, 0, 0] ^= 1  # no longer the radiance's rgb: stored as it is
    for name, values, drop in (("both", rgb, []), ("rgb_only", rgb, [RADIANCE.key]), ("own_rgb", own, [])):
        with h5py.File(tmp_path / f"{name}_work.h5", "w") as work:
            work.attrs["width"] = 6
            work.create_dataset(RADIANCE.key, data=radiance)
            work.create_dataset(RGB.key, data=values)
            pack(work, tmp_path / f"{name}.h5", drop, {})
        with h5py.File(tmp_path / f"{name}.h5") as h5:
            derived = name == "both"
            stored = h5[RGB.key]
            assert (stored.attrs["encoding"] == "srgb_of_radiance") == derived
            assert (stored.id.get_storage_size() == 0) == derived
            assert np.array_equal(read_frames(stored), values) and np.array_equal(read_frames(stored, 1), values[1])
    with h5py.File(tmp_path / "both.h5", "a") as h5:
        del h5[RADIANCE.key]
        with pytest.raises(SampleError, match="derived from frames/radiance, which the file lacks"):
            read_frames(h5[RGB.key], 0)


@pytest.mark.parametrize("encoding", ["float16+delta2", "log16+left", "srgb_of_depth"])
def test_an_encoding_or_predictor_this_reader_does_not_know_is_refused(tmp_path, encoding):
    with h5py.File(tmp_path / "a.h5", "w") as h5:
        stored = h5.create_dataset(NORMALS.key, data=np.zeros((1, 2, 2, 3), np.uint16))
        stored.attrs.update({**encoding_attrs(ENCODINGS[NORMALS.key]), "encoding": encoding})
        with pytest.raises(SampleError, match=re.escape(f"encoding '{encoding}', which this reader does not know")):
            read_frames(stored)
