"""The one event-window reader against a brute-force search of the whole `events/t`."""

import h5py
import numpy as np
import pytest

from eventkubric.contract.event_window import EventWindow, read_events
from eventkubric.errors import SampleError
from eventkubric.events import EventWriter
from eventkubric.events.eventarray import make_events


def write_events_file(path, t, t_end):
    rng = np.random.default_rng(1)
    events = make_events(rng.integers(0, 64, len(t)), rng.integers(0, 48, len(t)), t,
                         rng.choice(np.array([-1, 1], np.int8), len(t)))
    with h5py.File(path, "w") as handle:
        writer = EventWriter(handle, chunk_events=1024)
        writer.append(events)
        writer.close(t_end_us=t_end)
    return events


@pytest.fixture
def sparse_stream(tmp_path):
    """Random sorted times with empty milliseconds, ties, events exactly on ms boundaries and a long gap."""
    rng = np.random.default_rng(3)
    t = np.concatenate([rng.integers(0, 60_000, 3000), np.repeat(np.arange(10_000, 20_000, 1000), 7),
                        rng.integers(90_000, 91_500, 500)])
    t = np.sort(t[(t < 30_000) | (t >= 50_000)])
    path = tmp_path / "events.h5"
    return path, write_events_file(path, t, t_end=95_000)


def test_index_and_span_equal_a_full_searchsorted(sparse_stream):
    path, events = sparse_stream
    t = events["t"]
    rng = np.random.default_rng(4)
    boundaries = np.arange(0, 100_001, 1000)  # every ms edge, through and beyond the end
    probes = np.concatenate([boundaries, boundaries - 1, boundaries + 1, rng.integers(-100, 200_000, 300),
                             t[rng.integers(0, len(t), 100)], [-5, 0, 95_000, 10**9]])
    with h5py.File(path, "r") as h5:
        window = EventWindow(h5)
        assert len(window) == len(t)
        for side in ("left", "right"):
            np.testing.assert_array_equal(window.indices(probes, side), np.searchsorted(t, probes, side=side))
        starts = rng.integers(-1000, 110_000, 200)
        for start, stop in zip(starts, starts + rng.integers(-50, 5000, 200)):
            a, b = window.span(int(start), int(stop))
            expected = np.flatnonzero((t >= start) & (t < stop))
            assert (a, b) == ((expected[0], expected[-1] + 1) if len(expected) else (a, a)), (start, stop)
            np.testing.assert_array_equal(window.events(int(start), int(stop)), events[a:b])
        assert window.span(30_000, 50_000) == (np.searchsorted(t, 30_000),) * 2  # the gap: empty
        assert window.span(None, None) == (0, len(t))
        np.testing.assert_array_equal(window.events(60_000, None), events[t >= 60_000])


def test_read_events_opens_paths_and_handles(sparse_stream):
    path, events = sparse_stream
    np.testing.assert_array_equal(read_events(path), events)
    with h5py.File(path, "r") as h5:
        np.testing.assert_array_equal(read_events(h5["events"], 1000, 2000),
                                      events[(events["t"] >= 1000) & (events["t"] < 2000)])


def test_an_empty_stream_has_only_empty_windows(tmp_path):
    path = tmp_path / "none.h5"
    write_events_file(path, np.zeros(0, np.int64), t_end=4000)
    with h5py.File(path, "r") as h5:
        window = EventWindow(h5)
        assert len(window) == 0 and window.span(0, 5000) == (0, 0) and len(window.events()) == 0


def test_a_file_without_events_is_a_sample_error_naming_it(tmp_path):
    path = tmp_path / "empty.h5"
    with h5py.File(path, "w") as handle:
        handle.create_group("frames")
    with pytest.raises(SampleError, match=r"empty\.h5: has no events/x"):
        read_events(path)
    with pytest.raises(SampleError, match="missing"):
        read_events(tmp_path / "gone.h5")
