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

from dataclasses import dataclass

import numpy as np

from eventkubric.contract.conventions import EVENT_DTYPE

ADDR_Y, ADDR_X, VECT_BASE_X, VECT_12, VECT_8, TIME_LOW, TIME_HIGH = 0x0, 0x2, 0x3, 0x4, 0x5, 0x6, 0x8
COORD_MASK = 0x7FF
MASK_BITS = 12


CHUNK_WORDS = 1 << 22  # decoded a chunk at a time (about 120 bytes a word while decoding), state carried


@dataclass
class Evt3State:
    """What a stream carries from one chunk to the next: the latest time words, row and vector base."""

    high: int = -1  # the last TIME_HIGH value, -1 before any
    loops: int = 0  # 2^24 µs wraps counted so far
    low: int = -1
    y: int = 0
    base: int = 0  # x of the next pixel of a vector
    polarity: int = 0


def latest(is_kind: np.ndarray, values: np.ndarray, before: int = 0) -> np.ndarray:
    """At every word, the value of the last word of a kind at or before it (`before` where none is)."""
    where = np.maximum.accumulate(np.where(is_kind, np.arange(len(values)), -1))
    return np.where(where >= 0, values[np.maximum(where, 0)], before)


def decode_chunk(words: np.ndarray, state: Evt3State) -> tuple[np.ndarray, int]:
    """Events of a run of words after `state` (updated in place), and how many had no time yet."""
    kind, value = (words >> 12).astype(np.int64), (words & 0xFFF).astype(np.int64)
    is_high = kind == TIME_HIGH
    high_words = value[is_high]
    drops = np.diff(high_words, prepend=state.high if state.high >= 0 else high_words[:1]) < -(1 << 11)
    loops = state.loops + np.cumsum(drops)  # a TIME_HIGH drop of more than half its range: a wrap
    high = np.zeros(len(kind), dtype=np.int64)
    high[is_high] = (loops << 24) | (high_words << 12)
    high = latest(is_high, high, (state.loops << 24) | (state.high << 12) if state.high >= 0 else -1)
    low = latest(kind == TIME_LOW, value, state.low)
    y = latest(kind == ADDR_Y, value & COORD_MASK, state.y)
    is_base = kind == VECT_BASE_X
    width = np.where(kind == VECT_12, 12, np.where(kind == VECT_8, 8, 0))
    moved = np.cumsum(width) - width  # pixels the vectors before each word (in this chunk) moved the base by
    anchor = latest(is_base, (value & COORD_MASK) - moved, state.base)
    polarity = latest(is_base, (value >> 11) & 1, state.polarity)
    carries = np.flatnonzero((kind == ADDR_X) | (width > 0))
    mask = np.where(kind[carries] == ADDR_X, 1, value[carries] & np.where(width[carries] == 8, 0xFF, 0xFFF))
    row, offset = np.nonzero((mask[:, None] >> np.arange(MASK_BITS)) & 1)  # stream order, then pixel order
    word = carries[row]
    single = kind[word] == ADDR_X
    events = np.empty(len(word), dtype=EVENT_DTYPE)
    events["x"] = np.where(single, value[word] & COORD_MASK, anchor[word] + moved[word] + offset)
    events["y"] = y[word]
    events["t"] = high[word] | low[word]
    events["p"] = np.where(np.where(single, value[word] >> 11, polarity[word]) & 1, 1, -1)
    if len(kind):
        state.high = int(high_words[-1]) if len(high_words) else state.high
        state.loops, state.low, state.y = int(loops[-1]) if len(loops) else state.loops, int(low[-1]), int(y[-1])
        state.base, state.polarity = int(anchor[-1] + moved[-1] + width[-1]), int(polarity[-1])
    timed = (high[word] >= 0) & (low[word] >= 0)
    return events[timed], int(np.count_nonzero(~timed))


def decode_evt3(words: np.ndarray, chunk: int = CHUNK_WORDS) -> tuple[np.ndarray, int]:
    """CD events (EVENT_DTYPE, times in µs of the sensor clock) of an EVT 3.0 word stream, in stream order,
    and the number dropped for coming before the stream's first full time."""
    words = np.asarray(words, dtype="<u2")
    state, parts, unclocked = Evt3State(), [np.empty(0, EVENT_DTYPE)], 0
    for start in range(0, len(words), chunk):
        events, dropped = decode_chunk(words[start:start + chunk], state)
        parts.append(events)
        unclocked += dropped
    return np.concatenate(parts), unclocked
