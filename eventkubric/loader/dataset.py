"""`EventKubricDataset`: the torch Dataset training code iterates over (contract).

One item is one sample file seen at `num_steps` tracking frames: an event representation per step built
from the `num_events` events before it, plus `traj_per_sample` tracks visible at some step. Files are
opened inside `__getitem__` and closed before it returns, so no HDF5 handle is ever shared between
DataLoader workers. Only the event slices the windows cover are read, located through `events/ms_to_idx`.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch

from eventkubric.contract.event_window import EventWindow
from eventkubric.contract.layout import read_split
from eventkubric.contract.sample_file import open_sample
from eventkubric.errors import ConfigError, SampleError
from eventkubric.loader import compact as compact_items
from eventkubric.loader import geometry, sampling
from eventkubric.loader.augment import NORMALIZE_MODES, ViewChange, add_noise, normalize_stack
from eventkubric.loader.buffers import BufferPool
from eventkubric.loader.protocols import get_protocol
from eventkubric.loader.representations import histogram_from_weights, nested_splat, voxel_from_weights
from eventkubric.loader.sample_file import EventSlices, SampleMeta, read_meta, read_tracks
from eventkubric.seeding import stage_rng

REPRESENTATIONS = ("mixed_density", "voxel_grid", "histogram")


@dataclass
class _Clip:
    """One view of a sample before track selection: stack [S,C,h,w], tracks [S,N,2], visibility [S,N]."""

    stack: np.ndarray
    tracks: np.ndarray
    visibility: np.ndarray
    num_events: np.ndarray


@dataclass
class _Read:
    """What one pass over the sample file yields: sizes, frames, events of all windows, all tracks."""

    meta: SampleMeta
    frames: np.ndarray
    windows: list[tuple[int, int]]
    twin_windows: list[tuple[int, int]]
    events: EventSlices
    tracks: np.ndarray
    visibility: np.ndarray


class EventKubricDataset(torch.utils.data.Dataset):
    """Items of an EventKubric dataset root (ROOT/samples/*.h5, ROOT/splits/<split>.txt); see docs/data.md.

    Item keys (tensors): representations [S,C,H,W] f32, tracks [S,N,2] f32 (x, y), visibility [S,N] f32,
    queries [N,3] f32 (step, x, y), track_mask [N] f32, num_events [S] i64, frames [S] i64,
    timestamps [S] i64 (us), index i64; with `with_twin` also twin_representations, twin_tracks,
    twin_visibility, twin_queries, twin_track_mask, twin_num_events, twin_time_index [S] i64 (item step
    of each twin step) and twin_rotation i64 (counter-clockwise quarter turns). Track k of the twin is
    track k of the item. With `compact`, the representations are int16 event counts, not yet
    normalised: `eventkubric.loader.compact.expand_batch` normalises them on the training device.

    `protocol` is "eventkubric" (default) or "etap" (ETAP's evaluation loader, see protocols.py);
    `start_frame` / `frame_stride` override its tracking frames, `normalize=None` takes its default.
    `files` lists sample files to read instead of the split (`root` and `split` then unused), e.g. one
    imported recording.
    """

    def __init__(self, root: str | Path, split: str = "train", *, num_steps: int = 24,
                 num_events: int = 400_000, representation: str = "mixed_density", num_bins: int = 10,
                 normalize: str | None = None, traj_per_sample: int = 256, with_twin: bool = False,
                 crop_size: tuple[int, int] | None = None, flip_prob: float = 0.0, noise_std: float = 0.0,
                 seed: int = 0, compact: bool = False, protocol: str = "eventkubric",
                 start_frame: int | None = None, frame_stride: int | None = None,
                 files: list[str | Path] | None = None):
        self.protocol = get_protocol(protocol)
        normalize = self.protocol.normalize if normalize is None else normalize
        if representation not in REPRESENTATIONS:
            raise ConfigError(f"representation '{representation}' is unknown; choose from {REPRESENTATIONS}")
        if normalize not in NORMALIZE_MODES:
            raise ConfigError(f"normalize '{normalize}' is unknown; choose from {NORMALIZE_MODES}")
        for name, value in (("num_steps", num_steps), ("num_events", num_events), ("num_bins", num_bins),
                            ("traj_per_sample", traj_per_sample)):
            if value < 1:
                raise ConfigError(f"{name} must be >= 1, got {value}")
        if not 0 <= flip_prob <= 1 or noise_std < 0:
            raise ConfigError(f"need 0 <= flip_prob <= 1 and noise_std >= 0, got {flip_prob}, {noise_std}")
        if crop_size is not None and (len(crop_size) != 2 or min(crop_size) < 1):
            raise ConfigError(f"crop_size must be two positive ints (height, width), got {crop_size}")
        if compact:
            compact_items.check_compact(representation, noise_std, normalize)
        self.root = Path(root)
        self.split = split
        self.num_steps, self.num_events = num_steps, num_events
        self.start_frame, self.frame_stride = start_frame, frame_stride
        self.representation, self.num_bins, self.normalize = representation, num_bins, normalize
        self.traj_per_sample, self.with_twin = traj_per_sample, with_twin
        self.crop_size = tuple(crop_size) if crop_size is not None else None
        self.flip_prob, self.noise_std, self.seed = flip_prob, noise_std, seed
        self.compact = compact
        self._fits_int16: set[Path] = set()
        self.epoch = 0
        self._pool: BufferPool | None = None
        self.entries = read_split(self.root, split) if files is None else [(i, Path(f)) for i, f in enumerate(files)]
        missing = [path for _, path in self.entries if not path.is_file()]
        if missing:
            raise SampleError(f"{missing[0]}: sample file is missing ({len(missing)} of {len(self.entries)} "
                              f"in split '{split}'); regenerate with eventkubric-gen or edit the split file")

    @property
    def channels(self) -> int:
        """Channels C of each representation."""
        return 2 if self.representation == "histogram" else self.num_bins

    def set_epoch(self, epoch: int) -> None:
        """Draw fresh tracks and augmentations for a new epoch (call before creating the iterator)."""
        self.epoch = epoch

    def __len__(self) -> int:
        return len(self.entries)

    def __getstate__(self) -> dict[str, Any]:
        """Pickled for spawned workers without the (large, process-private) buffer pool."""
        return {**self.__dict__, "_pool": None}

    def _buffer(self, shape: tuple[int, ...]) -> np.ndarray:
        if self._pool is None:
            self._pool = BufferPool()
        return self._pool.empty(shape, compact_items.COMPACT_DTYPE if self.compact else np.float32)

    def __getitem__(self, i: int) -> dict[str, torch.Tensor]:
        index, path = self.entries[i]
        rng = stage_rng(self.seed, index, f"data/epoch{self.epoch}")
        read = self._read(path)
        meta = read.meta
        view = ViewChange.draw(rng, meta.height, meta.width, self._crop(path, meta), self.flip_prob)
        windows = [read.events.window(a, b) for a, b in read.windows]
        clips = [self._clip(windows, read.tracks, read.visibility, view, meta)]
        if self.with_twin:
            t_end = int(meta.timestamps[-1])
            twin_windows = [geometry.time_invert_events(read.events.window(a, b), t_end)
                            for a, b in reversed(read.twin_windows)]
            twin = self._clip(twin_windows, *geometry.time_invert_tracks(read.tracks, read.visibility),
                              view, meta)
            turns = int(rng.integers(4)) if view.height == view.width else 2 * int(rng.integers(2))
            clips.append(_Clip(geometry.rotate_image(twin.stack, turns),
                               geometry.rotate_points(twin.tracks, turns, view.height, view.width),
                               twin.visibility, twin.num_events))
        chosen = self.protocol.choose_tracks(rng, clips[0].visibility, self.traj_per_sample)
        item: dict[str, Any] = {"index": torch.tensor(index), "frames": torch.from_numpy(read.frames),
                                "timestamps": torch.from_numpy(meta.timestamps[read.frames])}
        for prefix, clip in zip(("", "twin_"), clips):
            item.update({prefix + k: v for k, v in self._finish(clip, chosen, rng).items()})
        if self.with_twin:
            item["twin_time_index"] = torch.arange(self.num_steps - 1, -1, -1)
            item["twin_rotation"] = torch.tensor(turns)
        return item

    def _crop(self, path: Path, meta: SampleMeta) -> tuple[int, int] | None:
        if self.crop_size is not None and (self.crop_size[0] > meta.height or self.crop_size[1] > meta.width):
            raise ConfigError(f"crop_size {self.crop_size} exceeds the {meta.height}x{meta.width} images of "
                              f"{path}; choose a crop no larger than the images")
        return self.crop_size

    def _read(self, path: Path) -> _Read:
        """Event windows (item and twin) located via ms_to_idx, their events, and the tracks."""
        fields = ("x", "y", "t", "p") if self.representation == "voxel_grid" else ("x", "y", "p")
        with open_sample(path) as h5:
            meta = read_meta(h5, path)
            if self.num_steps > meta.num_frames:
                raise SampleError(f"{path}: has {meta.num_frames} frames, fewer than num_steps="
                                  f"{self.num_steps}; lower num_steps")
            frames = self.protocol.frames(meta.num_frames, self.num_steps, self.start_frame, self.frame_stride)
            if frames[-1] >= meta.num_frames:
                raise SampleError(f"{path}: has {meta.num_frames} frames, but the {self.protocol.name} protocol "
                                  f"tracks up to frame {frames[-1]}; lower num_steps, start_frame or frame_stride")
            if frames[0] == 0:
                raise SampleError(f"{path}: the {self.protocol.name} protocol's first step is frame 0, which no "
                                  f"events precede, so its stack would be empty; use num_steps <= "
                                  f"{meta.num_frames - 1} or start_frame >= 1")
            window = EventWindow(h5)
            ends = self.protocol.window_bounds(window, meta, frames, "left")
            windows = list(zip(np.maximum(ends - self.num_events, 0), ends))
            twin_windows = []
            if self.with_twin:
                starts = self.protocol.window_bounds(window, meta, frames, "right")
                twin_windows = list(zip(starts, np.minimum(starts + self.num_events, meta.num_events)))
            events = EventSlices(window, windows + twin_windows, fields)
            tracks, visibility = read_tracks(h5, frames)
        self._to_pixel_weights(events, meta)
        if self.compact and path not in self._fits_int16:  # the windows of a file never change
            compact_items.check_counts_fit(events.arrays["index"], meta.height * meta.width, path)
            self._fits_int16.add(path)
        return _Read(meta, frames, windows, twin_windows, events, tracks, visibility)

    def _to_pixel_weights(self, events: EventSlices, meta: SampleMeta) -> None:
        """Replace x, y by flat pixel indices and p by weights (float32; int16 for compact items) once."""
        x, y = events.arrays.pop("x"), events.arrays.pop("y")
        if len(x) and (int(x.max()) >= meta.width or int(y.max()) >= meta.height):
            raise SampleError(f"{meta.path}: events lie outside the {meta.width}x{meta.height} image "
                              f"(max x {x.max()}, max y {y.max()}); regenerate the sample")
        index = y.astype(np.int32)
        index *= meta.width
        index += x
        events.arrays["index"] = index
        weight_type = compact_items.COMPACT_DTYPE if self.compact else np.float32
        events.arrays["p"] = events.arrays["p"].astype(weight_type)

    def _clip(self, windows: list[dict[str, np.ndarray]], tracks: np.ndarray, visibility: np.ndarray,
              view: ViewChange, meta: SampleMeta) -> _Clip:
        """Representation per window, cropped/flipped by `view`, then normalised."""
        stack = self._buffer((len(windows), self.channels, view.height, view.width))
        in_place = view.keeps(meta.height, meta.width)
        scratch = None if in_place else self._buffer((self.channels, meta.height, meta.width))
        for step, events in enumerate(windows):
            target = stack[step] if in_place else scratch
            self._represent(events, meta.height, meta.width, target)
            if not in_place:
                stack[step] = view.image(scratch)
        if not self.compact:  # compact items are normalised on the device (data/compact.py)
            normalize_stack(stack, self.normalize)
        moved = view.points(tracks)
        visible = visibility & geometry.inside_image(moved, view.height, view.width)
        counts = np.array([len(w["index"]) for w in windows], dtype=np.int64)
        return _Clip(stack, moved, visible, counts)

    def _represent(self, events: dict[str, np.ndarray], height: int, width: int, out: np.ndarray) -> None:
        index, weight = events["index"][None], events["p"][None]
        if self.representation == "mixed_density":
            nested_splat(index, weight, self.num_bins, height, width, out=out, counts=self.protocol.channel_counts)
        elif self.representation == "voxel_grid":
            out[:] = voxel_from_weights(index, weight, events["t"], self.num_bins, height, width)
        else:
            out[:] = histogram_from_weights(index, weight, height, width)

    def _finish(self, clip: _Clip, chosen: np.ndarray, rng: np.random.Generator) -> dict[str, torch.Tensor]:
        """Noise the stack, gather and pad the chosen tracks, place queries; as tensors."""
        per_channel = None
        if self.representation == "mixed_density":
            per_channel = np.stack([self.protocol.channel_counts(int(n), self.num_bins) for n in clip.num_events])
        stack = add_noise(clip.stack, rng, self.noise_std, per_channel)
        offset = np.float32(self.protocol.coordinate_offset)
        tracks, visible, mask = sampling.pad_tracks(clip.tracks[:, chosen] + offset, clip.visibility[:, chosen],
                                                    self.traj_per_sample)
        queries = sampling.first_visible_queries(tracks, visible)
        return {"representations": torch.from_numpy(stack), "tracks": torch.from_numpy(tracks),
                "visibility": torch.from_numpy(visible.astype(np.float32)),
                "queries": torch.from_numpy(queries), "track_mask": torch.from_numpy(mask),
                "num_events": torch.from_numpy(clip.num_events)}
