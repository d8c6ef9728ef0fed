"""Preview one sample as a video (MP4) or GIF: per frame interval, events as red (+) and blue (-) pixels,
tracks as coloured dots with short tails (hollow where occluded), optionally beside the RGB frame.

Frame k of the video shows the events with t in [t_{k-1}, t_k) and the tracks at frame k, so the video has
exactly num_frames frames at the sample's frame rate.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Iterable, Iterator

import cv2
import h5py
import numpy as np

from eventkubric.contract.codecs import read_frames
from eventkubric.contract.event_window import EventWindow
from eventkubric.contract.recording import frame_times
from eventkubric.contract.sample_file import open_sample
from eventkubric.contract.schema import ATTR, EVENT_NOISE, EVENT_P, EVENT_X, EVENT_Y, RGB, TRACK_POINTS, TRACK_VISIBLE
from eventkubric.errors import InputError

POSITIVE = (255, 40, 40)
NEGATIVE = (40, 80, 255)
NOISE = (150, 150, 150)  # events the simulator flagged as noise (events/noise), whatever their polarity
BACKGROUND = (0, 0, 0)


def event_image(events: EventWindow, start_us: int, stop_us: int, height: int, width: int) -> np.ndarray:
    """RGB image of the events in [start, stop): the last event at each pixel wins; noise events are grey
    where the file flags them."""
    image = np.zeros((height, width, 3), dtype=np.uint8)
    image[:] = BACKGROUND
    a, b = events.span(start_us, stop_us)
    if b > a:
        x, y, p = (events.column(f.name, a, b) for f in (EVENT_X, EVENT_Y, EVENT_P))
        colours = np.where((p > 0)[:, None], POSITIVE, NEGATIVE)
        if EVENT_NOISE.name in events.group:
            colours[events.column(EVENT_NOISE.name, a, b)] = NOISE
        image[y, x] = colours
    return image


def track_colours(count: int) -> np.ndarray:
    if not count:
        return np.zeros((0, 3), int)
    hues = (np.arange(count) * 179 // max(count, 1)).astype(np.uint8)
    hsv = np.stack([hues, np.full(count, 220, np.uint8), np.full(count, 255, np.uint8)], axis=-1)
    return cv2.cvtColor(hsv[None], cv2.COLOR_HSV2RGB)[0].astype(int)


def some_tracks(h5: h5py.File, most: int, num_frames: int) -> tuple[np.ndarray, np.ndarray]:
    """Points [n, T, 2] and visibility [n, T] of up to `most` tracks spread over the sample's list (none
    for a recording, which has no tracks)."""
    count = h5[TRACK_POINTS.key].shape[0] if TRACK_POINTS.key in h5 else 0
    chosen = np.unique(np.linspace(0, count - 1, min(most, count)).astype(int)) if count and most else []
    if not len(chosen):
        return np.zeros((0, num_frames, 2), np.float32), np.zeros((0, num_frames), bool)
    return h5[TRACK_POINTS.key][:][chosen], h5[TRACK_VISIBLE.key][:][chosen].astype(bool)


def draw_tracks(image: np.ndarray, points: np.ndarray, visible: np.ndarray, frame: int, scale: int,
                tail: int, colours: np.ndarray) -> None:
    """Tracks at `frame` on an image already upscaled by `scale` (pixel centre (i, j) -> (i+0.5)*scale)."""
    radius = max(2, scale)
    to_px = lambda xy: tuple(int(round(v)) for v in (xy + 0.5) * scale)  # noqa: E731
    for n in range(len(points)):
        colour = tuple(int(c) for c in colours[n])
        for k in range(max(0, frame - tail), frame):
            if visible[n, k] and visible[n, k + 1]:
                cv2.line(image, to_px(points[n, k]), to_px(points[n, k + 1]), colour, 1, cv2.LINE_AA)
        if np.isfinite(points[n, frame]).all():
            cv2.circle(image, to_px(points[n, frame]), radius, colour, -1 if visible[n, frame] else 1,
                       cv2.LINE_AA)


def tracked_frame(window: EventWindow, span_us: tuple[int, int], size: tuple[int, int], scale: int,
                  tracks: tuple[np.ndarray, np.ndarray, int], tail: int, colours: np.ndarray) -> np.ndarray:
    """The events of [start, stop) upscaled by `scale`, with tracks (points, visible, frame) drawn over."""
    image = event_image(window, *span_us, *size)
    image = np.ascontiguousarray(np.repeat(np.repeat(image, scale, 0), scale, 1))
    draw_tracks(image, *tracks, scale, tail, colours)
    return image


def preview_frames(h5: h5py.File, scale: int, tail: int, max_tracks: int,
                   with_rgb: bool) -> Iterator[np.ndarray]:
    height, width = int(h5.attrs[ATTR.height]), int(h5.attrs[ATTR.width])
    stamps = frame_times(h5)
    points, visible = some_tracks(h5, max_tracks, len(stamps))
    colours = track_colours(len(points))
    window = EventWindow(h5)
    for k in range(len(stamps)):
        start = int(stamps[k - 1]) if k else int(stamps[0])
        events = tracked_frame(window, (start, int(stamps[k])), (height, width), scale, (points, visible, k),
                               tail, colours)
        if with_rgb:
            rgb = np.repeat(np.repeat(read_frames(h5[RGB.key], k), scale, 0), scale, 1)
            events = np.concatenate([rgb, events], axis=1)
        yield even_sized(events)


def even_sized(image: np.ndarray) -> np.ndarray:
    """Pad to even width and height (H.264 with yuv420p needs both)."""
    pad_y, pad_x = image.shape[0] % 2, image.shape[1] % 2
    return np.pad(image, ((0, pad_y), (0, pad_x), (0, 0))) if pad_y or pad_x else image


def check_video_path(out: Path) -> None:
    if out.suffix.lower() not in (".mp4", ".gif"):
        raise InputError(f"video output '{out}' must end in .mp4 or .gif")


def write_video(frames: Iterable[np.ndarray], out: Path, fps: float) -> int:
    """Write RGB frames as an MP4 or GIF under a temporary name, renamed when complete; returns the count."""
    import imageio.v2 as imageio

    check_video_path(out)
    suffix = out.suffix.lower()
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(f".{out.stem}.tmp{suffix}")
    options = {"fps": fps, "macro_block_size": 1, "quality": 8} if suffix == ".mp4" else \
        {"duration": 1.0 / fps, "loop": 0}
    count = 0
    with imageio.get_writer(tmp, **options) as writer:
        for frame in frames:
            writer.append_data(frame)
            count += 1
    tmp.replace(out)
    return count


def write_preview(sample: Path, out: Path, scale: int = 0, tail: int = 5, max_tracks: int = 256,
                  with_rgb: bool = False) -> int:
    """Write the video; returns the number of frames written."""
    check_video_path(out)
    with open_sample(sample) as h5:
        if with_rgb and RGB.key not in h5:
            raise InputError(f"{sample}: has no RGB frames (a real recording holds events only); drop --rgb")
        scale = scale or max(1, 256 // min(int(h5.attrs[ATTR.height]), int(h5.attrs[ATTR.width])))
        return write_video(preview_frames(h5, scale, tail, max_tracks, with_rgb), out, float(h5.attrs[ATTR.fps]))


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("sample", help="a sample file (DATASET/samples/sample_XXXXXX.h5)")
    parser.add_argument("--out", required=True, help="output .mp4 or .gif")
    parser.add_argument("--rgb", action="store_true", help="show the RGB frames side by side")
    parser.add_argument("--scale", type=int, default=0, help="integer upscaling (0: at least 256 px)")
    parser.add_argument("--tail", type=int, default=5, help="frames of track history drawn")
    parser.add_argument("--max-tracks", type=int, default=256)


def run(args: argparse.Namespace) -> int:
    if args.scale < 0 or args.tail < 0 or args.max_tracks < 0:
        raise InputError("--scale, --tail and --max-tracks must be >= 0")
    count = write_preview(Path(args.sample), Path(args.out), args.scale, args.tail, args.max_tracks, args.rgb)
    print(f"wrote {args.out} ({count} frames)")
    return 0
