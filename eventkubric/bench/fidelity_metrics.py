"""Event fidelity metrics: how close the events of interpolated frames are to those of a dense render.

Both event streams cover the same keyframe intervals (k, k+1]; the dense render is the truth. Counts are
compared per pixel and polarity (pixel-map correlation), per (pixel, interval) (normalised L1) and in
time inside the interval (8-bin histogram of each event's fractional position in its interval), so a
variant that makes the right number of events at the wrong place or time is not scored as right.
Where in the interval a variant goes wrong is read from its events per tenth of the interval against the
truth's (`tenth_ratio`), split into events that continue their pixel's previous polarity and events that
reverse it: a signal whose slope flips at a keyframe (render noise, shading that is linear between
keyframes) must first travel back through the contrast threshold, so its events come late in the interval.
"""

from __future__ import annotations

import numpy as np

TIME_BINS = 8
TENTHS = 10


def interval_of(t_us: np.ndarray, key_times: np.ndarray) -> np.ndarray:
    """Index i of the interval (key_i, key_{i+1}] holding each event time."""
    return np.clip(np.searchsorted(key_times, t_us, side="left") - 1, 0, len(key_times) - 2)


def phase_counts(events: np.ndarray, key_times: np.ndarray, bins: int) -> np.ndarray:
    """Events in each of `bins` equal parts of their interval (k, k+1], summed over intervals."""
    t = events["t"].astype(np.int64)
    i = interval_of(t, key_times)
    start, length = key_times[i], key_times[i + 1] - key_times[i]
    fraction = (t - start) / length  # in (0, 1]
    index = np.clip(np.ceil(fraction * bins).astype(np.int64) - 1, 0, bins - 1)
    return np.bincount(index, minlength=bins).astype(np.float64)


def time_histogram(events: np.ndarray, key_times: np.ndarray, bins: int = TIME_BINS) -> np.ndarray:
    """Fraction of events in each of `bins` equal parts of their interval (sums to 1; zeros if empty)."""
    counts = phase_counts(events, key_times, bins)
    return counts / max(counts.sum(), 1.0)


def reverses_polarity(events: np.ndarray, width: int) -> np.ndarray:
    """True for each event whose pixel's previous event had the other polarity (False for a pixel's first)."""
    pixel = events["y"].astype(np.int64) * width + events["x"]
    order = np.argsort(pixel, kind="stable")  # events are in time order, so each pixel's stay in it
    p, px = events["p"][order], pixel[order]
    flipped = np.zeros(len(events), dtype=bool)
    flipped[1:] = (px[1:] == px[:-1]) & (p[1:] != p[:-1])
    out = np.empty_like(flipped)
    out[order] = flipped
    return out


def tenth_ratios(events: np.ndarray, truth: np.ndarray, key_times: np.ndarray, width: int) -> dict[str, list]:
    """Events per tenth of the interval over the truth's (None where the truth has none), for all events and
    split by whether they continue or reverse their pixel's previous polarity."""
    def ratio(a: np.ndarray, b: np.ndarray) -> list[float | None]:
        counts, counts_truth = phase_counts(a, key_times, TENTHS), phase_counts(b, key_times, TENTHS)
        return [round(float(c / d), 3) if d else None for c, d in zip(counts, counts_truth)]

    flip, flip_truth = reverses_polarity(events, width), reverses_polarity(truth, width)
    return {"tenth_ratio": ratio(events, truth),
            "tenth_ratio_continuing": ratio(events[~flip], truth[~flip_truth]),
            "tenth_ratio_reversing": ratio(events[flip], truth[flip_truth]),
            "reversing_share": float(flip.mean()) if len(flip) else 0.0,
            "dense_reversing_share": float(flip_truth.mean()) if len(flip_truth) else 0.0}


def _pixel_map(events: np.ndarray, polarity: int, height: int, width: int) -> np.ndarray:
    chosen = events[events["p"] == polarity]
    return np.bincount(chosen["y"].astype(np.int64) * width + chosen["x"], minlength=height * width)


def _correlation(a: np.ndarray, b: np.ndarray) -> float:
    if a.std() == 0 or b.std() == 0:
        return float(np.array_equal(a, b))
    return float(np.corrcoef(a, b)[0, 1])


def _interval_counts(events: np.ndarray, key_times: np.ndarray, height: int, width: int) -> np.ndarray:
    i = interval_of(events["t"].astype(np.int64), key_times)
    flat = (i * height + events["y"].astype(np.int64)) * width + events["x"]
    return np.bincount(flat, minlength=(len(key_times) - 1) * height * width)


def event_fidelity(events: np.ndarray, truth: np.ndarray, key_times: np.ndarray, height: int,
                   width: int) -> dict[str, float | list[float]]:
    """Scores of `events` against the dense render's `truth` events over the keyframe intervals."""
    hist, hist_truth = time_histogram(events, key_times), time_histogram(truth, key_times)
    counts, counts_truth = (_interval_counts(e, key_times, height, width) for e in (events, truth))
    return {
        "events": int(len(events)), "dense_events": int(len(truth)),
        "count_ratio": len(events) / max(len(truth), 1),
        "pixel_correlation_pos": _correlation(*(_pixel_map(e, 1, height, width) for e in (events, truth))),
        "pixel_correlation_neg": _correlation(*(_pixel_map(e, -1, height, width) for e in (events, truth))),
        "interval_count_l1": float(np.abs(counts - counts_truth).sum() / max(counts_truth.sum(), 1)),
        "time_histogram": hist.round(4).tolist(), "dense_time_histogram": hist_truth.round(4).tolist(),
        "time_histogram_l1": float(np.abs(hist - hist_truth).sum()),
        **tenth_ratios(events, truth, key_times, width),
    }
