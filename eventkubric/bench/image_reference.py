"""References that learn nothing: pyramidal Lucas-Kanade (OpenCV) on a sample's rendered frames, and on
its event stacks.

They answer a question the trained tracker's score cannot: do the rendered frames of a test item carry
the motion its tracks describe, at this image size, and how much of it do its events keep? A tracker
that scores below them is held back by what it has learnt, not by the data. `image_reference` reads
`frames/rgb` (sRGB) at the item's tracking frames; `event_reference` reads the item's own
representations, each step's EVENT_CHANNELS longest-window channels summed in absolute value (where
events fell lately, whatever their sign). Both need items in the sample's own pixels (no crop, no flip).
"""

from __future__ import annotations

import math
from collections.abc import Callable

import cv2
import numpy as np
import torch

from eventkubric.contract.codecs import read_frames
from eventkubric.contract.sample_file import open_sample
from eventkubric.contract.schema import RGB
from eventkubric.errors import ConfigError, SampleError

WINDOW_PX = 9  # Lucas-Kanade window side, in pixels of the finest level
EVENT_CHANNELS = 3  # of a stack's channels (longest window first), the ones the event reference sums
COARSEST_LEVEL_PX = 16  # the pyramid stops before a level smaller than this


def pyramid_levels(height: int, width: int) -> int:
    """Levels above the finest one, so that the coarsest level stays at least COARSEST_LEVEL_PX wide."""
    return max(0, int(math.floor(math.log2(min(height, width) / COARSEST_LEVEL_PX))))


def lucas_kanade_tracks(gray: np.ndarray, queries: np.ndarray) -> np.ndarray:
    """gray [T, H, W] uint8, queries [N, 3] as (step, x, y) -> tracks [T, N, 2] (x, y).

    Each point is carried from frame to frame from its query step on; before it, and wherever the flow
    is lost, it holds its last position. Pixel centres are at integers, as OpenCV and the contract agree.
    """
    steps, height, width = gray.shape
    levels = pyramid_levels(height, width)
    start = np.clip(np.rint(queries[:, 0]).astype(int), 0, steps - 1)
    tracks = np.repeat(queries[None, :, 1:].astype(np.float32), steps, axis=0)
    current = queries[:, 1:].astype(np.float32).copy()
    for t in range(1, steps):
        moving = start < t
        if moving.any():
            found, status, _ = cv2.calcOpticalFlowPyrLK(
                gray[t - 1], gray[t], current[moving].reshape(-1, 1, 2), None,
                winSize=(WINDOW_PX, WINDOW_PX), maxLevel=levels)
            ok = status.reshape(-1).astype(bool)
            index = np.flatnonzero(moving)[ok]
            current[index] = found.reshape(-1, 2)[ok]
        tracks[t] = current
    return tracks


def _gray_frames(path, frames: np.ndarray) -> np.ndarray:
    with open_sample(path) as h5:
        if RGB.key not in h5:
            raise SampleError(f"{path}: has no {RGB.key}, which the image reference reads; generate with a "
                              f"profile that keeps the rgb frames")
        rgb = read_frames(h5[RGB.key], frames)  # an item's frames increase, as h5py's selection needs
    return np.stack([cv2.cvtColor(image, cv2.COLOR_RGB2GRAY) for image in rgb])


def _check_own_pixels(dataset) -> None:
    if dataset.crop_size is not None or dataset.flip_prob > 0 or dataset.protocol.coordinate_offset != 0:
        raise ConfigError("the image reference tracks the sample's own pixels: load the test set without "
                          "crop_size or flip_prob, with the eventkubric protocol")


def _always_visible(tracks: list[np.ndarray], batch: dict) -> tuple[torch.Tensor, torch.Tensor]:
    pred = torch.from_numpy(np.stack(tracks)).to(batch["tracks"].device, batch["tracks"].dtype)
    return pred, torch.ones(pred.shape[:3], dtype=torch.bool, device=pred.device)


def image_reference(dataset) -> Callable[[dict], tuple[torch.Tensor, torch.Tensor]]:
    """A baseline for `evaluate(..., references=...)`: Lucas-Kanade on the rendered frames of each item
    of `dataset` (an EventKubricDataset), every point always visible."""
    _check_own_pixels(dataset)
    paths = dict(dataset.entries)

    def predict(batch: dict) -> tuple[torch.Tensor, torch.Tensor]:
        return _always_visible([lucas_kanade_tracks(_gray_frames(paths[int(index)], frames.cpu().numpy()),
                                                    queries.cpu().numpy())
                                for index, frames, queries in zip(batch["index"], batch["frames"], batch["queries"])],
                               batch)

    return predict


def event_images(representations: np.ndarray) -> np.ndarray:
    """[T, C, H, W] event stacks -> [T, H, W] uint8: the absolute sum of the EVENT_CHANNELS longest-window
    channels, its 1st to 99th percentile over the item spread over 0-255."""
    activity = np.abs(representations[:, :EVENT_CHANNELS]).sum(axis=1)
    low, high = np.percentile(activity, [1, 99])
    return np.clip((activity - low) / max(high - low, 1e-6) * 255.0, 0, 255).astype(np.uint8)


def event_reference(dataset) -> Callable[[dict], tuple[torch.Tensor, torch.Tensor]]:
    """Like `image_reference`, on each item's event stacks (`event_images`) instead of its frames."""
    _check_own_pixels(dataset)

    def predict(batch: dict) -> tuple[torch.Tensor, torch.Tensor]:
        return _always_visible([lucas_kanade_tracks(event_images(stacks.cpu().numpy()), queries.cpu().numpy())
                                for stacks, queries in zip(batch["representations"], batch["queries"])], batch)

    return predict
