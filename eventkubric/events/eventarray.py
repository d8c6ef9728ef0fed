"""The event record shared by the simulator, the event file and its readers (tonic-style structured array)."""

from __future__ import annotations

import numpy as np

from eventkubric.contract.conventions import EVENT_DTYPE


def make_events(x: np.ndarray, y: np.ndarray, t: np.ndarray, p: np.ndarray) -> np.ndarray:
    """Pack parallel x, y, t, p arrays into one structured array of EVENT_DTYPE."""
    events = np.empty(len(t), dtype=EVENT_DTYPE)
    events["x"], events["y"], events["t"], events["p"] = x, y, t, p
    return events


def empty_events() -> np.ndarray:
    return np.empty(0, dtype=EVENT_DTYPE)
