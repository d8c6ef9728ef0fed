"""Loader items whose representations are the rendered frames instead of events.

`bench learning` trains the same tracker on these and on the event stacks of the same samples, at the
same steps, tracks and twins, so the difference between the two scores is what the events carry less (or
more) than the images. Each step's stack holds the log intensity of the frame at that step in every
channel, standardised per item (events are standardised by the loader too). The twin sees the frames of
the mirrored steps turned as the loader turns its events.
"""

from __future__ import annotations

import numpy as np
import torch
from torch.utils.data import Dataset

from eventkubric.config.events import EventsConfig
from eventkubric.contract.codecs import read_frames
from eventkubric.contract.sample_file import open_sample
from eventkubric.contract.schema import RADIANCE
from eventkubric.errors import SampleError
from eventkubric.events.sensor import linear_to_log
from eventkubric.loader.geometry import rotate_image


def log_grey(path, frames: np.ndarray) -> np.ndarray:
    """[S, H, W] float32 log luminance of `frames/radiance` at the given (increasing) frames, as the event
    simulator takes it (the default events.log_eps), standardised."""
    with open_sample(path) as h5:
        if RADIANCE.key not in h5:
            raise SampleError(f"{path}: has no {RADIANCE.key}, which frame items read; generate with a "
                              "profile that keeps the radiance frames")
        radiance = read_frames(h5[RADIANCE.key], frames)
    grey = np.stack([linear_to_log(frame, EventsConfig().log_eps) for frame in radiance])
    return ((grey - grey.mean()) / max(grey.std(), 1e-6)).astype(np.float32)


class FrameItems(Dataset):
    """`dataset` (an EventKubricDataset without crops or flips) with its representations replaced."""

    def __init__(self, dataset) -> None:
        self.dataset = dataset
        self.paths = dict(dataset.entries)
        self.channels = dataset.channels

    def __len__(self) -> int:
        return len(self.dataset)

    def set_epoch(self, epoch: int) -> None:
        self.dataset.set_epoch(epoch)

    def __getitem__(self, i: int) -> dict[str, torch.Tensor]:
        item = dict(self.dataset[i])
        grey = torch.from_numpy(log_grey(self.paths[int(item["index"])], item["frames"].numpy()))
        stack = grey[:, None].expand(-1, self.channels, -1, -1).contiguous()
        item["representations"] = stack
        if "twin_representations" in item:
            mirrored = stack[item["twin_time_index"]]
            item["twin_representations"] = rotate_image(mirrored, int(item["twin_rotation"]))
        return item
