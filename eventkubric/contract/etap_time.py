"""The time base and pixel offset of the ETAP export, shared by its writer (`eventkubric export-etap`) and
the loader's `etap` protocol, which must map times exactly as the export did.

ETAP places frame k at k*2.0/95 s whatever the frame rate and puts pixel centres at +0.5.
"""

from __future__ import annotations

import numpy as np

ETAP_FRAMES = 96
ETAP_DURATION_S = 2.0
RASTER_OFFSET = 0.5


def time_scale(fps: float, map_time: bool) -> float:
    """Factor from our time base (frame k at k/fps s) to ETAP's (frame k at k*2.0/95 s)."""
    return ETAP_DURATION_S / (ETAP_FRAMES - 1) * fps if map_time else 1.0


def exported_event_ns(t_us: np.ndarray, scale: float) -> np.ndarray:
    """Event times as the export writes them: int64 ns on ETAP's time base (`scale` from time_scale)."""
    return np.round(np.asarray(t_us).astype(np.float64) * 1000.0 * scale).astype(np.int64)
