"""ROS 2 bags of `event_camera_msgs/msg/EventPacket` (the ros-event-camera drivers), read without ROS: the
sqlite storage (`.db3`) and MCAP (`.mcap`, chunks uncompressed), messages in CDR.

A packet's payload is in its `encoding`: `evt3` payloads, joined in order, make one EVT 3.0 stream
(`evt3_decode`); `libcaer` payloads (DAVIS) are 8-byte events, a u32 with x in bits 17..31, y in bits
2..16 and polarity in bit 1, then an i32 time in µs that counts from the message's `time_base` (ns) and
wraps after 2^31 µs, counted within a packet; `libcaer_cmp` payloads are 16-bit words like EVT 3.0's
with rows and columns swapped (`libcaer_cmp_events`). Other encodings (`mono`, ...) are refused.
"""

from __future__ import annotations

import sqlite3
import struct
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from eventkubric.contract.conventions import EVENT_DTYPE
from eventkubric.dataset.evt3_decode import COORD_MASK, decode_evt3, latest
from eventkubric.errors import InputError

ROS_EVENT_PACKET = "event_camera_msgs/msg/EventPacket"
MCAP_MAGIC = b"\x89MCAP0\r\n"
MCAP_FOOTER, MCAP_SCHEMA, MCAP_CHANNEL, MCAP_MESSAGE, MCAP_CHUNK, MCAP_DATA_END = 0x02, 0x03, 0x04, 0x05, 0x06, 0x0F
LIBCAER_DTYPE = np.dtype([("data", "<u4"), ("t", "<i4")])
LIBCAER_WRAP_US = 1 << 31


class Reader:
    """Little-endian fields in order; CDR aligns each to its own size (`aligned`), MCAP does not."""

    def __init__(self, data: bytes | memoryview, aligned: bool):
        self.data, self.pos, self.aligned = memoryview(data), 0, aligned

    def take(self, fmt: str) -> Any:
        size = struct.calcsize(fmt)
        if self.aligned:
            self.pos += -self.pos % size
        if self.pos + size > len(self.data):
            raise InputError("a record ends before its fields do; the bag is truncated")
        value = struct.unpack_from("<" + fmt, self.data, self.pos)[0]
        self.pos += size
        return value

    def octets(self, length_fmt: str = "I") -> bytes:
        length = self.take(length_fmt)
        if self.pos + length > len(self.data):
            raise InputError("a record is shorter than its stated length; the bag is truncated")
        self.pos += length
        return bytes(self.data[self.pos - length:self.pos])

    def string(self) -> str:
        return self.octets().rstrip(b"\x00").decode("utf-8", "replace")


@dataclass(frozen=True)
class Packet:
    """One EventPacket message: sensor size, payload encoding, time base (ns) and payload."""

    size: tuple[int, int]
    encoding: str
    time_base_ns: int
    payload: bytes


def event_packet(data: bytes) -> Packet:
    """A CDR-serialised event_camera_msgs/msg/EventPacket."""
    if data[:2] != b"\x00\x01":
        raise InputError("a ROS message is not little-endian CDR (encapsulation 0x0001)")
    message = Reader(memoryview(data)[4:], aligned=True)
    message.take("i"), message.take("I"), message.string()  # header: stamp, frame_id
    height, width = message.take("I"), message.take("I")
    message.take("Q")  # seq
    time_base = message.take("Q")
    encoding = message.string()
    message.take("B")  # is_bigendian
    return Packet((width, height), encoding, time_base, message.octets())


def db3_messages(path: Path) -> tuple[str, list[bytes]]:
    """Topic and messages (by time) of the first EventPacket topic of a sqlite bag."""
    try:
        with sqlite3.connect(f"file:{path}?mode=ro", uri=True) as db:
            topics = db.execute("SELECT id, name FROM topics WHERE type = ?", (ROS_EVENT_PACKET,)).fetchall()
            if not topics:
                raise InputError(f"the bag has no {ROS_EVENT_PACKET} topic")
            rows = db.execute("SELECT data FROM messages WHERE topic_id = ? ORDER BY timestamp, id",
                              (topics[0][0],)).fetchall()
    except sqlite3.DatabaseError as exc:
        raise InputError(f"not a readable ROS 2 sqlite bag ({exc}); the file is truncated or damaged") from None
    return topics[0][1], [row[0] for row in rows]


def mcap_records(data: memoryview) -> list[tuple[int, memoryview]]:
    """(opcode, body) of the records in `data` up to DataEnd or the footer, chunks opened in place."""
    out, reader = [], Reader(data, aligned=False)
    while reader.pos < len(data):
        opcode, body = reader.take("B"), memoryview(reader.octets("Q"))
        if opcode in (MCAP_DATA_END, MCAP_FOOTER):
            break
        if opcode == MCAP_CHUNK:
            chunk = Reader(body, aligned=False)
            chunk.take("Q"), chunk.take("Q"), chunk.take("Q"), chunk.take("I")  # times, size, crc
            compression = chunk.string()
            if compression:
                raise InputError(f"MCAP chunks compressed with {compression!r}; re-record uncompressed or "
                                 "convert the bag with `ros2 bag convert` first")
            out.extend(mcap_records(memoryview(chunk.octets("Q"))))
        else:
            out.append((opcode, body))
    return out


def mcap_messages(path: Path) -> tuple[str, list[bytes]]:
    """Topic and messages (by log time) of the first EventPacket channel of an MCAP file."""
    data = path.read_bytes()
    if not data.startswith(MCAP_MAGIC):
        raise InputError("not an MCAP file (no MCAP magic at the start)")
    schemas, channels, messages = {}, {}, []
    for opcode, body in mcap_records(memoryview(data)[len(MCAP_MAGIC):]):
        record = Reader(body, aligned=False)
        if opcode == MCAP_SCHEMA:
            schema = record.take("H")
            schemas[schema] = record.string()
        elif opcode == MCAP_CHANNEL:
            channel, schema = record.take("H"), record.take("H")
            channels[channel] = (schema, record.string())
        elif opcode == MCAP_MESSAGE:
            channel, sequence, log_time = record.take("H"), record.take("I"), record.take("Q")
            record.take("Q")  # publish time
            messages.append((log_time, sequence, channel, bytes(body[record.pos:])))
    wanted = [c for c, (schema, _) in channels.items() if schemas.get(schema) == ROS_EVENT_PACKET]
    if not wanted:
        raise InputError(f"the bag has no {ROS_EVENT_PACKET} channel")
    chosen = sorted((m for m in messages if m[2] == wanted[0]), key=lambda m: m[:2])
    return channels[wanted[0]][1], [m[3] for m in chosen]


def libcaer_events(packet: Packet) -> np.ndarray:
    """The events of one libcaer packet (EVENT_DTYPE, µs since the epoch of its time base)."""
    if len(packet.payload) % LIBCAER_DTYPE.itemsize:
        raise InputError("a libcaer packet is not whole 8-byte events; the bag is truncated")
    raw = np.frombuffer(packet.payload, LIBCAER_DTYPE)
    low = raw["t"].astype(np.int64)
    wraps = np.cumsum(np.diff(low, prepend=low[:1]) < 0)
    events = np.empty(len(raw), EVENT_DTYPE)
    events["t"] = packet.time_base_ns // 1000 + low + wraps * LIBCAER_WRAP_US
    events["x"], events["y"] = (raw["data"] >> 17) & 0x7FFF, (raw["data"] >> 2) & 0x7FFF
    events["p"] = np.where((raw["data"] >> 1) & 1, 1, -1)
    return events


@dataclass
class CmpState:
    """What libcaer_cmp carries from packet to packet: the column and the vector base row and polarity."""

    x: int = 0
    base: int = 0
    polarity: int = 0


def libcaer_cmp_events(packet: Packet, state: CmpState) -> np.ndarray:
    """The events of one libcaer_cmp packet: 16-bit words, code in bits 12..15 (0 TIME_HIGH, 1 TIME_LOW:
    bits 12..23 / 0..11 of the µs after the packet's time base (ns), both 0 at its start; 2 ADDR_X; 3 ADDR_Y:
    an event at the column, polarity in bit 11; 4 VECT_BASE_Y: row and polarity; 5 VECT_8: a mask of 8
    rows from the base, which moves on by 8). Events outside the sensor are dropped, as the codec does."""
    words = np.frombuffer(packet.payload[:len(packet.payload) // 2 * 2], "<u2")
    kind, value = (words >> 12).astype(np.int64), (words & 0xFFF).astype(np.int64)
    time = packet.time_base_ns // 1000 + (latest(kind == 0, value << 12) | latest(kind == 1, value))
    x = latest(kind == 2, value & COORD_MASK, state.x)
    is_base, width = kind == 4, np.where(kind == 5, 8, 0)
    moved = np.cumsum(width) - width
    anchor = latest(is_base, (value & COORD_MASK) - moved, state.base)
    polarity = latest(is_base, (value >> 11) & 1, state.polarity)
    carries = np.flatnonzero((kind == 3) | (kind == 5))
    mask = np.where(kind[carries] == 3, 1, value[carries] & 0xFF)
    row, offset = np.nonzero((mask[:, None] >> np.arange(8)) & 1)
    word = carries[row]
    single = kind[word] == 3
    events = np.empty(len(word), EVENT_DTYPE)
    y = np.where(single, value[word] & COORD_MASK, anchor[word] + moved[word] + offset)
    events["t"], events["x"], events["y"] = time[word], x[word], y
    events["p"] = np.where(np.where(single, value[word] >> 11, polarity[word]) & 1, 1, -1)
    if len(kind):
        state.x, state.polarity = int(x[-1]), int(polarity[-1])
        state.base = int(anchor[-1] + moved[-1] + width[-1])
    width_px, height_px = packet.size
    return events[(x[word] < width_px) & (y < height_px)]


def read_ros2_bag(path: Path) -> tuple[np.ndarray, tuple[int, int], dict[str, Any], str]:
    """Events, sensor size, header facts and reader description of a ROS 2 bag (.db3 or .mcap)."""
    topic, messages = (mcap_messages if path.suffix.lower() == ".mcap" else db3_messages)(path)
    packets = [event_packet(data) for data in messages]
    encodings, sizes = {p.encoding for p in packets}, {p.size for p in packets}
    if len(encodings) > 1 or not encodings <= {"evt3", "libcaer", "libcaer_cmp"} or len(sizes) > 1:
        raise InputError(f"event packets of encodings {sorted(encodings)} and sizes {sorted(sizes)}; one "
                         "encoding (evt3, libcaer or libcaer_cmp) and one size are read")
    header: dict[str, Any] = {"topic": topic, "packets": len(packets), "encoding": next(iter(encodings), "")}
    if header["encoding"].startswith("libcaer"):
        state = CmpState()
        decode = (lambda p: libcaer_cmp_events(p, state)) if header["encoding"] == "libcaer_cmp" else libcaer_events
        events = np.concatenate([decode(p) for p in packets] or [np.empty(0, EVENT_DTYPE)])
        reader = f"eventkubric ros_bags ({header['encoding']} packets)"
    else:
        body = b"".join(p.payload for p in packets)
        events, header["events_before_first_time"] = decode_evt3(np.frombuffer(body[:len(body) // 2 * 2], "<u2"))
        reader = "eventkubric evt3_decode over the packets' payloads"
    return events, next(iter(sizes), (0, 0)), header, reader
