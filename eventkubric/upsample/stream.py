"""`upsample_frames`: the rendered frames plus adaptively interpolated ones, streamed in time order.

Only two rendered frames (the ends of the current interval) and one batch of interpolated frames are held
at a time, so memory does not grow with the number of frames or sub-frames; the events stage consumes the
stream as it comes. With `lanes` > 1 (gen: the worker's share of the cores), that many intervals are
interpolated at once, each whole by its own interpolator on `upsample.threads` torch threads, so a
sample's bytes do not depend on the lanes; the stream then holds up to `lanes` intervals' frames.
"""

from __future__ import annotations

from collections import deque
from concurrent.futures import Future, ThreadPoolExecutor
from typing import Any, Iterator, Mapping

import numpy as np

from eventkubric.config.devices import torch_device
from eventkubric.config.settings import Config
from eventkubric.errors import InputError
from eventkubric.upsample.interpolators import FramePair, Interpolator
from eventkubric.upsample.registry import make_interpolator
from eventkubric.upsample.schedule import MotionTally, motion_map, subframe_count, subframe_times
from eventkubric.upsample.threads import torch_threads

REQUIRED = ("radiance", "forward_flow", "backward_flow", "depth", "timestamps")


def read_timestamps(frames: Mapping[str, Any]) -> np.ndarray:
    """The frames' integer-us timestamps, checked to be strictly increasing."""
    missing = [key for key in REQUIRED if key not in frames]
    if missing:
        raise InputError(f"frames lack {missing}; the upsampler needs {list(REQUIRED)} (render them first)")
    timestamps = np.asarray(frames["timestamps"][:])
    if timestamps.ndim != 1 or len(timestamps) < 1 or not np.issubdtype(timestamps.dtype, np.integer):
        raise InputError(f"frames/timestamps must be a 1-D integer array (us), got {timestamps.dtype} "
                         f"{timestamps.shape}")
    if np.any(np.diff(timestamps) <= 0):
        raise InputError("frames/timestamps must be strictly increasing")
    if len(frames["radiance"]) != len(timestamps):
        raise InputError(f"{len(frames['radiance'])} radiance frames but {len(timestamps)} timestamps")
    return timestamps.astype(np.int64)


def read_frame(frames: Mapping[str, Any], k: int, with_depth: bool) -> dict[str, np.ndarray]:
    """Frame k's radiance, flows and (if asked) depth as float32 arrays, shapes checked."""
    frame = {key: np.asarray(frames[key][k], dtype=np.float32) for key in ("radiance", "forward_flow",
                                                                          "backward_flow")}
    if with_depth:
        frame["depth"] = np.asarray(frames["depth"][k], dtype=np.float32)
    h, w = frame["radiance"].shape[:2]
    expected = {"radiance": (h, w, 3), "forward_flow": (h, w, 2), "backward_flow": (h, w, 2), "depth": (h, w)}
    for key, array in frame.items():
        if array.shape != expected[key]:
            raise InputError(f"frames/{key}[{k}] has shape {array.shape}, expected {expected[key]}")
    return frame


def frame_pair(a: dict[str, np.ndarray], b: dict[str, np.ndarray]) -> FramePair:
    return FramePair(a["radiance"], b["radiance"], a["forward_flow"], b["backward_flow"],
                     a.get("depth"), b.get("depth"))


def interpolate_interval(interpolator: Interpolator, pair: FramePair, t0: int, t1: int, n: int,
                         batch_size: int) -> Iterator[tuple[int, np.ndarray]]:
    """The n - 1 frames strictly inside (t0, t1), computed `batch_size` at a time."""
    times = subframe_times(t0, t1, n)
    for start in range(0, len(times), batch_size):
        chunk = times[start:start + batch_size]
        images = interpolator(pair, ((chunk - t0) / (t1 - t0)).tolist())
        for t_us, image in zip(chunk, images):
            yield int(t_us), image


def intervals(frames: Mapping[str, Any], timestamps: np.ndarray, cfg: Config, needs_depth: bool,
              tally: MotionTally | None) -> Iterator[tuple[int, int, int, dict[str, np.ndarray], FramePair]]:
    """Each interval's (t0, t1, sub-frame count n, its first rendered frame, the pair), read in order;
    `timestamps`: the frames' (`read_timestamps`)."""
    current = read_frame(frames, 0, needs_depth)
    for k in range(len(timestamps) - 1):
        following = read_frame(frames, k + 1, needs_depth)
        t0, t1 = int(timestamps[k]), int(timestamps[k + 1])
        motion = motion_map(current["forward_flow"], following["backward_flow"])
        n = subframe_count(float(motion.max(initial=0.0)), cfg.upsample, t1 - t0, label=f"{k}->{k + 1}")
        if tally is not None:
            tally.add(motion, n)
        yield t0, t1, n, current, frame_pair(current, following)
        current = following


def upsample_frames(frames: Mapping[str, Any], cfg: Config, tally: MotionTally | None = None,
                    lanes: int = 1) -> Iterator[tuple[int, np.ndarray]]:
    """Yield (t_us, linear radiance [H,W,3] float32) from frame 0 to frame T-1, rendered frames included.

    `tally`, if given, is told every interval's motion and sub-frame count as the stream goes; `lanes`:
    intervals interpolated at once (CPU only)."""
    ucfg = cfg.upsample
    timestamps = read_timestamps(frames)
    lanes = lanes if torch_device(ucfg.device, "upsample.device").type == "cpu" else 1
    if lanes <= 1:
        interpolator = make_interpolator(ucfg.interpolator, ucfg)
        for t0, t1, n, first, pair in intervals(frames, timestamps, cfg, interpolator.needs_depth, tally):
            yield t0, first["radiance"]
            yield from interpolate_interval(interpolator, pair, t0, t1, n, ucfg.batch_size)
    else:
        yield from _in_lanes(frames, timestamps, cfg, tally, lanes)
    yield int(timestamps[-1]), read_frame(frames, len(timestamps) - 1, False)["radiance"]


def _in_lanes(frames: Mapping[str, Any], timestamps: np.ndarray, cfg: Config, tally: MotionTally | None,
              lanes: int) -> Iterator[tuple[int, np.ndarray]]:
    """The intervals' frames as `upsample_frames` yields them, `lanes` intervals computed at once. Interval
    k runs on interpolator k % lanes, free again by then since at most `lanes` are in flight; torch's
    thread count is set once for the whole stream, so no lane's call changes it under another."""
    ucfg = cfg.upsample
    interpolators = [make_interpolator(ucfg.interpolator, ucfg) for _ in range(lanes)]

    def whole(k: int, pair: FramePair, t0: int, t1: int, n: int) -> list[tuple[int, np.ndarray]]:
        return list(interpolate_interval(interpolators[k % lanes], pair, t0, t1, n, ucfg.batch_size))

    pending: deque[tuple[int, np.ndarray, Future]] = deque()
    with torch_threads(ucfg.threads), ThreadPoolExecutor(lanes, thread_name_prefix="upsample") as pool:
        for k, (t0, t1, n, first, pair) in enumerate(intervals(frames, timestamps, cfg, interpolators[0].needs_depth,
                                                               tally)):
            if len(pending) == lanes:
                yield from _finished(pending.popleft())
            pending.append((t0, first["radiance"], pool.submit(whole, k, pair, t0, t1, n)))
        while pending:
            yield from _finished(pending.popleft())


def _finished(entry: tuple[int, np.ndarray, Future]) -> Iterator[tuple[int, np.ndarray]]:
    t0, radiance, future = entry
    yield t0, radiance
    yield from future.result()
