"""ROS 2 bags (`dataset/ros_bags.py`): the vectorised libcaer and libcaer_cmp decoders against plain loops
written from the codec's definition, word by word, on the MCAP fixture cut from a real DAVIS346 bag
(tests/dataset/data/real/README.md) and on a libcaer packet whose 2^31 µs time wraps."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from eventkubric.cli import main
from eventkubric.contract.conventions import EVENT_DTYPE
from eventkubric.contract.event_window import read_events
from eventkubric.dataset.import_recording import contract_order
from eventkubric.dataset.ros_bags import (CmpState, Packet, event_packet, libcaer_cmp_events, libcaer_events,
                                          mcap_messages)

MCAP = Path(__file__).parent / "data" / "real" / "davis346_libcaer_cmp.mcap"


def cmp_loop(packets: list[Packet]) -> np.ndarray:
    """libcaer_cmp one word at a time: column, vector row and polarity carried over packets, time not."""
    rows, x, base, polarity = [], 0, 0, 0
    for packet in packets:
        high = low = 0
        width, height = packet.size
        for word in np.frombuffer(packet.payload, "<u2").tolist():
            code, value = word >> 12, word & 0xFFF
            t = packet.time_base_ns // 1000 + (high | low)
            if code == 0:
                high = value << 12
            elif code == 1:
                low = value
            elif code == 2:
                x = value & 0x7FF
            elif code == 3 and x < width and (value & 0x7FF) < height:
                rows.append((x, value & 0x7FF, t, 1 if value >> 11 else -1))
            elif code == 4:
                base, polarity = value & 0x7FF, value >> 11
            elif code == 5:
                rows += [(x, base + i, t, 1 if polarity else -1) for i in range(8)
                         if value >> i & 1 and x < width and base + i < height]
                base += 8
    return np.array(rows, dtype=EVENT_DTYPE)


def test_libcaer_cmp_matches_a_plain_loop_on_a_real_davis346_bag(tmp_path):
    topic, messages = mcap_messages(MCAP)
    packets = [event_packet(m) for m in messages]
    assert topic == "/event_camera/events" and {p.encoding for p in packets} == {"libcaer_cmp"}
    state = CmpState()
    ours = np.concatenate([libcaer_cmp_events(p, state) for p in packets])
    reference = cmp_loop(packets)
    assert len(ours) == 35722 and np.array_equal(ours, reference)
    assert main(["import", str(MCAP), str(tmp_path / "rec.h5")]) == 0
    reference["t"] -= reference["t"].min()
    assert np.array_equal(read_events(tmp_path / "rec.h5"), contract_order(reference, 346))


def test_libcaer_times_wrap_after_2_to_the_31_us_within_a_packet():
    x, y, on = np.array([3, 300, 7]), np.array([2, 200, 9]), np.array([1, 0, 1])
    low = np.array([(1 << 31) - 5, (1 << 31) - 1, 4], dtype=np.int64)
    raw = np.empty(3, [("data", "<u4"), ("t", "<i4")])
    raw["data"] = (x << 17) | (y << 2) | (on << 1) | 1
    raw["t"] = low.astype(np.uint32).view(np.int32)
    events = libcaer_events(Packet((346, 260), "libcaer", 1_000_000_000, raw.tobytes()))
    assert events["t"].tolist() == [1_000_000 + (1 << 31) - 5, 1_000_000 + (1 << 31) - 1, 1_000_000 + (1 << 31) + 4]
    assert events["x"].tolist() == [3, 300, 7] and events["y"].tolist() == [2, 200, 9]
    assert events["p"].tolist() == [1, -1, 1]
