"""How the three ROS-derived fixtures beside this script were cut from the Apache-2.0 test bags of
ros-event-camera (see README.md); run it on fetched copies of the bags to make them again:

    python make_fixtures.py TEST_EVENTS_1.db3 TEST_DATA_EVT3_TRIGGER_0.db3 TEST_EVENTS_2_0.mcap
"""

from __future__ import annotations

import sqlite3
import struct
import sys
from pathlib import Path

from eventkubric.dataset.ros_bags import (MCAP_CHANNEL, MCAP_DATA_END, MCAP_FOOTER, MCAP_MAGIC, MCAP_MESSAGE,
                                          MCAP_SCHEMA, event_packet, mcap_records)

HERE = Path(__file__).parent
DB3_MESSAGES = 60  # of test_events_1.db3 (Prophesee VGA, 640x480, 517 messages)
RAW_MESSAGES = 40  # of test_data_evt3_trigger_0.db3 (Prophesee 1280x720, 105 messages)
MCAP_MESSAGES = 6  # of test_events_2_0.mcap (DAVIS346, libcaer_cmp, 100 messages)


def first_messages(source: Path, target: Path, count: int) -> None:
    """A bag with the schema and the first `count` messages of `source`."""
    target.unlink(missing_ok=True)
    with sqlite3.connect(source) as old, sqlite3.connect(target) as new:
        for (sql,) in old.execute("SELECT sql FROM sqlite_master WHERE sql IS NOT NULL"):
            new.execute(sql)
        for table in ("schema", "metadata", "topics", "message_definitions"):
            if old.execute("SELECT 1 FROM sqlite_master WHERE name = ?", (table,)).fetchone():
                rows = old.execute(f"SELECT * FROM {table}").fetchall()
                if rows:
                    new.executemany(f"INSERT INTO {table} VALUES ({','.join('?' * len(rows[0]))})", rows)
        rows = old.execute("SELECT * FROM messages ORDER BY timestamp, id LIMIT ?", (count,)).fetchall()
        new.executemany("INSERT INTO messages VALUES (?, ?, ?, ?)", rows)
    with sqlite3.connect(target) as new:
        new.execute("VACUUM")


def evt3_payloads(source: Path, target: Path, count: int) -> None:
    """The EVT 3.0 payloads of the first `count` packets as one raw file with a minimal header."""
    with sqlite3.connect(source) as db:
        rows = db.execute("SELECT data FROM messages ORDER BY timestamp, id LIMIT ?", (count,)).fetchall()
    payloads = [event_packet(data).payload for (data,) in rows]
    header = b"% evt 3.0\n% format EVT3;height=720;width=1280\n% geometry 1280x720\n% end\n"
    target.write_bytes(header + b"".join(payloads))


def record(opcode: int, body: bytes) -> bytes:
    return struct.pack("<BQ", opcode, len(body)) + body


def first_mcap_messages(source: Path, target: Path, count: int) -> None:
    """An MCAP file of the schema, the channel and the first `count` messages of `source`, unchunked."""
    records = mcap_records(memoryview(source.read_bytes())[len(MCAP_MAGIC):])
    kept = [(op, bytes(body)) for op, body in records if op in (MCAP_SCHEMA, MCAP_CHANNEL)]
    kept += [(op, bytes(body)) for op, body in records if op == MCAP_MESSAGE][:count]
    header = record(0x01, struct.pack("<I", 4) + b"ros2" + struct.pack("<I", 0))
    tail = record(MCAP_DATA_END, struct.pack("<I", 0)) + record(MCAP_FOOTER, struct.pack("<QQI", 0, 0, 0))
    target.write_bytes(MCAP_MAGIC + header + b"".join(record(op, body) for op, body in kept) + tail + MCAP_MAGIC)


if __name__ == "__main__":
    first_messages(Path(sys.argv[1]), HERE / "ros2_vga_evt3.db3", DB3_MESSAGES)
    evt3_payloads(Path(sys.argv[2]), HERE / "imx636_class.raw", RAW_MESSAGES)
    first_mcap_messages(Path(sys.argv[3]), HERE / "davis346_libcaer_cmp.mcap", MCAP_MESSAGES)
