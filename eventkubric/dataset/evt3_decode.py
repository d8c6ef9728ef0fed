"""Prophesee EVT 3.0 decoded from the format's definition, vectorised in numpy.

Why our own: the `evt3` package (0.4) does not count the 24-bit time wrap, so any recording longer than
16.7 s comes out wrong, and `faery` (0.7) holds the time at its maximum when a real stream steps TIME_LOW
back by a few µs, moving those events later (1,455 of the 219,596 events of a Gen4.1 sample by 1-11 µs).
Here every event takes the time the format defines, the latest TIME_HIGH and TIME_LOW before it, and a
TIME_HIGH that drops by more than half its range starts a new 2^24 µs loop. Checked event by event
against `evt3` on real recordings (tests/dataset/test_import.py).

Words (little-endian u2, type in bits 12..15): 0x0 ADDR_Y (y in bits 0..10), 0x2 ADDR_X (x, polarity in
bit 11: one event), 0x3 VECT_BASE_X (x, polarity), 0x4 VECT_12 / 0x5 VECT_8 (a mask of 12 / 8 pixels from
the base, which then moves on by 12 / 8), 0x6 TIME_LOW, 0x8 TIME_HIGH (time bits 0..11 / 12..23); triggers
(0xA), OTHERS (0xE) and CONTINUED words (0x7, 0xF) carry no CD event and are skipped. Events before the
first TIME_HIGH and TIME_LOW (a stream picked up mid-way) have no time and are dropped, and counted.
"""

from __future__ import annotations

import numpy as np

from eventkubric.contract.conventions import EVENT_DTYPE

ADDR_Y, ADDR_X, VECT_BASE_X, VECT_12, VECT_8, TIME_LOW, TIME_HIGH = 0x0, 0x2, 0x3, 0x4, 0x5, 0x6, 0x8
COORD_MASK = 0x7FF
TIME_LOOP_US = 1 << 24
MASK_BITS = 12


def latest(is_kind: np.ndarray, values: np.ndarray, before: int = 0) -> np.ndarray:
    """At every word, the value of the last word of a kind at or before it (`before` where none is)."""
    where = np.maximum.accumulate(np.where(is_kind, np.arange(len(values)), -1))
    return np.where(where >= 0, values[np.maximum(where, 0)], before)


def time_of_words(kind: np.ndarray, value: np.ndarray) -> np.ndarray:
    """The time in µs that holds at every word (int64), wraps of the 24-bit time counted."""
    high_words = value[kind == TIME_HIGH]
    loops = np.zeros(len(high_words), dtype=np.int64)
    loops[1:] = np.cumsum(np.diff(high_words) < -(1 << 11))  # a drop of more than half the range: a wrap
    high = np.zeros(len(kind), dtype=np.int64)
    is_high = kind == TIME_HIGH
    high[is_high] = (loops << 24) | (high_words.astype(np.int64) << 12)
    return latest(is_high, high) | latest(kind == TIME_LOW, value)


def decode_evt3(words: np.ndarray) -> tuple[np.ndarray, int]:
    """CD events (EVENT_DTYPE, times in µs of the sensor clock) of an EVT 3.0 word stream, in stream order,
    and the number dropped for coming before the stream's first full time."""
    words = np.asarray(words, dtype="<u2")
    kind, value = (words >> 12).astype(np.int64), (words & 0xFFF).astype(np.int64)
    time = time_of_words(kind, value)
    y = latest(kind == ADDR_Y, value & COORD_MASK)
    is_base = kind == VECT_BASE_X
    width = np.where(kind == VECT_12, 12, np.where(kind == VECT_8, 8, 0))
    moved = np.cumsum(width) - width  # pixels the vectors before each word moved the base by
    base = latest(is_base, value & COORD_MASK) + moved - latest(is_base, moved)
    vector_polarity = latest(is_base, value >> 11)
    carries = np.flatnonzero((kind == ADDR_X) | (width > 0))
    mask = np.where(kind[carries] == ADDR_X, 1, value[carries] & np.where(width[carries] == 8, 0xFF, 0xFFF))
    bits = (mask[:, None] >> np.arange(MASK_BITS)) & 1
    row, offset = np.nonzero(bits)  # row-major: stream order, then pixel order within a vector
    word = carries[row]
    single = kind[word] == ADDR_X
    events = np.empty(len(word), dtype=EVENT_DTYPE)
    events["x"] = np.where(single, value[word] & COORD_MASK, base[word] + offset)
    events["y"] = y[word]
    events["t"] = time[word]
    events["p"] = np.where(np.where(single, value[word] >> 11, vector_polarity[word]) & 1, 1, -1)
    clocked = max(int(np.argmax(kind == k)) if (kind == k).any() else len(kind) for k in (TIME_HIGH, TIME_LOW))
    timed = word > clocked
    return events[timed], int(np.count_nonzero(~timed))
