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
from eventkubric.contract.event_window import EventWindow
from eventkubric.contract.sample_file import open_sample
from eventkubric.contract.schema import ATTR, FRAME_TIMESTAMPS, RGB, TRACK_POINTS, TRACK_VISIBLE
from eventkubric.dataset.preview import draw_tracks, event_image, track_colours

COLUMNS = 2
CELL_PX = 128  # the shorter image side after integer upscaling (at least 1x)
TRACK_FRAMES = 4
TRACKS = 12


def _cell(path: Path, scale: int) -> np.ndarray:
    with open_sample(path) as h5:
        height, width = int(h5.attrs[ATTR.height]), int(h5.attrs[ATTR.width])
        stamps = h5[FRAME_TIMESTAMPS.key][:]
        last = min(TRACK_FRAMES, len(stamps) - 1)
        events = event_image(EventWindow(h5), int(stamps[0]), int(stamps[1]), height, width)
        count = h5[TRACK_POINTS.key].shape[0]
        chosen = np.unique(np.linspace(0, count - 1, min(TRACKS, count)).astype(int)) if count else []
        points = h5[TRACK_POINTS.key][:][chosen]
        visible = h5[TRACK_VISIBLE.key][:][chosen].astype(bool)
        rgb = h5[RGB.key][0]
    upscale = lambda image: np.ascontiguousarray(np.repeat(np.repeat(image, scale, 0), scale, 1))  # noqa: E731
    events = upscale(events)
    draw_tracks(events, points, visible, last, scale, last, track_colours(len(chosen)))
    return np.concatenate([upscale(rgb), events], axis=1)


def write_contact_sheet(paths: list[Path], out: Path) -> tuple[int, int]:
    """Write the PNG for `paths` (all of one image size); returns its (height, width)."""
    with open_sample(paths[0]) as h5:
        height, width = int(h5.attrs[ATTR.height]), int(h5.attrs[ATTR.width])
    scale = max(1, CELL_PX // min(height, width))
    cells = [_cell(p, scale) for p in paths]
    cells += [np.zeros_like(cells[0])] * (-len(cells) % COLUMNS)
    rows = [np.concatenate(cells[i:i + COLUMNS], axis=1) for i in range(0, len(cells), COLUMNS)]
    sheet = np.concatenate(rows, axis=0)
    encoded = cv2.imencode(".png", cv2.cvtColor(sheet, cv2.COLOR_RGB2BGR))[1]
    with atomic_path(out) as tmp:
        tmp.write_bytes(encoded.tobytes())
    return sheet.shape[:2]
