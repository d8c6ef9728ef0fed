"""An independent, literal per-pixel ESIM (the do-while loop of Rebecq et al. 2018) to check the simulator."""

import numpy as np
import pytest


def _reference_esim(log_frames, timestamps, c_pos, c_neg, refractory_us=0):
    """Scalar ESIM: per pixel, step the crossing level by +-C while it lies between the two frame values.

    Polarity follows the direction of change between frames, as in ESIM's C++ code; times are rounded to
    the nearest microsecond within (t0, t1]; sorted by (t, raster index, crossing order).
    """
    frames = np.asarray(log_frames, dtype=np.float64)
    _, height, width = frames.shape
    found = []
    for y in range(height):
        for x in range(width):
            reference, last = frames[0, y, x], None
            for i in range(1, len(frames)):
                a, b = frames[i - 1, y, x], frames[i, y, x]
                t0, t1 = int(timestamps[i - 1]), int(timestamps[i])
                if a == b:
                    continue
                polarity = 1 if b > a else -1
                threshold = c_pos if polarity > 0 else c_neg
                level = reference
                while True:
                    level += polarity * threshold
                    slack = 1e-9 * threshold
                    crossed = (a < level <= b + slack) if polarity > 0 else (b - slack <= level < a)
                    if not crossed:
                        break
                    t = min(max(round(t0 + (level - a) / (b - a) * (t1 - t0)), t0 + 1), t1)
                    if last is None or t - last >= refractory_us:
                        found.append((t, y * width + x, len(found), x, y, polarity))
                        last = t
                    reference = level
    found.sort()
    return [(x, y, t, p) for t, _, _, x, y, p in found]


@pytest.fixture
def reference_esim():
    return _reference_esim


@pytest.fixture
def as_tuples():
    return lambda events: [tuple(int(v) for v in e) for e in events]
