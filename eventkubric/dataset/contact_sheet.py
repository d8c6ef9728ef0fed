"""A contact sheet of a dataset: per sample its first RGB frame beside its first events (red +, blue -)
with a few tracks drawn over them, so the variety of scenes and the quality of the labels show at a glance.

Cells are laid out COLUMNS to a row; each cell is [RGB frame 0 | the events between frames 0 and 1 with
the tracks' paths over frames 0..k, dot at frame k], k = min(TRACK_FRAMES, T - 1), upscaled to about
CELL_PX. One frame interval of events keeps edges readable; several accumulate into a blur.
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from eventkubric.atomic import atomic_path
from eventkubric.contract.codecs import read_frames
from eventkubric.contract.event_window import EventWindow
from eventkubric.contract.sample_file import open_sample
from eventkubric.contract.recording import frame_times
from eventkubric.contract.schema import ATTR, RGB
from eventkubric.dataset.preview import draw_tracks, event_image, some_tracks, track_colours

COLUMNS = 2
CELL_PX = 128  # the shorter image side after integer upscaling (at least 1x)
TRACK_FRAMES = 4
TRACKS = 12


def _cell(path: Path, scale: int) -> np.ndarray:
    with open_sample(path) as h5:
        height, width = int(h5.attrs[ATTR.height]), int(h5.attrs[ATTR.width])
        stamps = frame_times(h5)
        last = min(TRACK_FRAMES, len(stamps) - 1)
        events = event_image(EventWindow(h5), int(stamps[0]), int(stamps[1]), height, width)
        points, visible = some_tracks(h5, TRACKS, len(stamps))
        rgb = read_frames(h5[RGB.key], 0) if RGB.key in h5 else np.zeros_like(events)  # a recording has no frames
    upscale = lambda image: np.ascontiguousarray(np.repeat(np.repeat(image, scale, 0), scale, 1))  # noqa: E731
    events = upscale(events)
    draw_tracks(events, points, visible, last, scale, last, track_colours(len(points)))
    return np.concatenate([upscale(rgb), events], axis=1)


def write_contact_sheet(paths: list[Path], out: Path) -> tuple[int, int]:
    """Write the PNG for `paths` (upscaled as the first; smaller cells padded, as recordings of other
    sensors are); returns its (height, width)."""
    with open_sample(paths[0]) as h5:
        height, width = int(h5.attrs[ATTR.height]), int(h5.attrs[ATTR.width])
    scale = max(1, CELL_PX // min(height, width))
    cells = [_cell(p, scale) for p in paths]
    size = np.max([cell.shape for cell in cells], axis=0)
    cells = [np.pad(cell, ((0, size[0] - cell.shape[0]), (0, size[1] - cell.shape[1]), (0, 0))) for cell in cells]
    cells += [np.zeros_like(cells[0])] * (-len(cells) % COLUMNS)
    rows = [np.concatenate(cells[i:i + COLUMNS], axis=1) for i in range(0, len(cells), COLUMNS)]
    sheet = np.concatenate(rows, axis=0)
    encoded = cv2.imencode(".png", cv2.cvtColor(sheet, cv2.COLOR_RGB2BGR))[1]
    with atomic_path(out) as tmp:
        tmp.write_bytes(encoded.tobytes())
    return sheet.shape[:2]
