"""Sensor-level statistics of an event stream, the same for a real recording and a simulated one, so the
two can be set side by side (`eventkubric bench sensor`, docs/events.md "Presets against real sensors").

The method, whatever the sensor:
- signal and background: an event is *supported* when at least SUPPORT_NEIGHBOURS of its 8 neighbours
  fired in the same or the previous SUPPORT_US bin (a background-activity filter in the manner of
  Delbruck's, on bins so it runs on whole arrays). Pixels with a supported event carry signal; the others
  carry none, and their events are the background activity.
- hot pixels: pixels whose unsupported events number at least HOT_MIN_EVENTS and HOT_FACTOR times the
  mean over all pixels; they are counted apart and left out of the background rate.
- background rate: events per second per pixel over the pixels that carry no signal and are not hot,
  silent pixels included.
- inter-event intervals: between consecutive events of one pixel (any polarity), pooled over all pixels:
  the minimum and the 1st percentile show the refractory period, the median the pixel's usual pace.
- polarity balance: the share of ON events, overall, among signal and among background events.
- event rate over time: events per 1 ms bin, as events/s.
"""

from __future__ import annotations

from typing import Any

import numpy as np

SUPPORT_US = 5_000
SUPPORT_NEIGHBOURS = 2
HOT_FACTOR = 10.0
HOT_MIN_EVENTS = 10
RATE_BIN_US = 1_000
NEIGHBOURS = [(dy, dx) for dy in (-1, 0, 1) for dx in (-1, 0, 1) if dy or dx]


def neighbour_counts(active: np.ndarray) -> np.ndarray:
    """How many of each pixel's 8 neighbours are set in the boolean image `active` (u1)."""
    padded = np.pad(active, 1).astype(np.uint8)
    height, width = active.shape
    return sum(padded[1 + dy:1 + dy + height, 1 + dx:1 + dx + width] for dy, dx in NEIGHBOURS)


def supported(events: np.ndarray, width: int, height: int, bin_us: int = SUPPORT_US,
              neighbours: int = SUPPORT_NEIGHBOURS) -> np.ndarray:
    """Per event (sorted by t): whether >= `neighbours` neighbours fired in its bin or the one before."""
    t = events["t"].astype(np.int64)
    bins = (t - (t[0] if len(t) else 0)) // bin_us
    starts = np.searchsorted(bins, np.arange(int(bins[-1]) + 2 if len(bins) else 1))
    out = np.zeros(len(t), bool)
    previous = np.zeros((height, width), np.uint8)
    for b in range(len(starts) - 1):
        low, high = starts[b], starts[b + 1]
        active = np.zeros((height, width), bool)
        active[events["y"][low:high], events["x"][low:high]] = True
        counts = neighbour_counts(active)
        y, x = events["y"][low:high], events["x"][low:high]
        out[low:high] = np.maximum(counts[y, x], previous[y, x]) >= neighbours
        previous = counts
    return out


def pixel_intervals(events: np.ndarray, width: int) -> np.ndarray:
    """Intervals in µs between consecutive events of the same pixel, all pixels pooled."""
    pixel = events["y"].astype(np.int64) * width + events["x"]
    order = np.lexsort((events["t"], pixel))
    t, pixel = events["t"][order].astype(np.int64), pixel[order]
    same = pixel[1:] == pixel[:-1]
    return np.diff(t)[same]


def share_on(p: np.ndarray) -> float | None:
    return round(float(np.mean(p > 0)), 4) if len(p) else None


def sensor_stats(events: np.ndarray, width: int, height: int) -> dict[str, Any]:
    """Every statistic of the module docstring for events sorted by t (EVENT_DTYPE)."""
    if not len(events):
        return {"num_events": 0}
    t = events["t"].astype(np.int64)
    duration_s = max(int(t[-1] - t[0]), 1) / 1e6
    pixels = width * height
    index = events["y"].astype(np.int64) * width + events["x"]
    signal = supported(events, width, height)
    signal_pixels = np.bincount(index[signal], minlength=pixels) > 0
    unsupported = np.bincount(index[~signal], minlength=pixels)
    hot = (unsupported >= HOT_MIN_EVENTS) & (unsupported >= HOT_FACTOR * unsupported.mean())
    quiet = ~signal_pixels & ~hot
    on_quiet = quiet[index]
    intervals = pixel_intervals(events, width)
    rate = np.bincount((t - t[0]) // RATE_BIN_US) * (1e6 / RATE_BIN_US)
    per_pixel = np.bincount(index, minlength=pixels)
    return {
        "num_events": int(len(events)), "duration_s": round(duration_s, 6), "size": [width, height],
        "active_pixel_share": round(float(np.mean(per_pixel > 0)), 4),
        "signal_pixel_share": round(float(signal_pixels.mean()), 4),
        "signal_event_share": round(float(signal.mean()), 4),
        "signal_rate_hz_per_signal_pixel": round(float(signal.sum() / max(signal_pixels.sum(), 1) / duration_s), 3),
        "background_rate_hz_per_pixel": round(float(on_quiet.sum() / max(quiet.sum(), 1) / duration_s), 4),
        "hot_pixel_share": round(float(hot.mean()), 6),
        "hot_pixel_rate_hz": round(float(unsupported[hot].mean() / duration_s), 2) if hot.any() else None,
        "interval_us": {"min": int(intervals.min()) if len(intervals) else None,
                        "p1": float(np.percentile(intervals, 1)) if len(intervals) else None,
                        "median": float(np.median(intervals)) if len(intervals) else None},
        "on_share": {"all": share_on(events["p"]), "signal": share_on(events["p"][signal]),
                     "background": share_on(events["p"][on_quiet])},
        "event_rate_hz": {"mean": round(float(rate.mean()), 1), "p5": float(np.percentile(rate, 5)),
                          "median": float(np.median(rate)), "p95": float(np.percentile(rate, 95)),
                          "max": float(rate.max()), "per_pixel_mean": round(float(rate.mean() / pixels), 4)},
    }
