"""`eventkubric track --checkpoint CKPT SAMPLE --out DIR`: a trained tracker run on one sample, a real
recording imported by `eventkubric import` or a generated one, from query points the user gives or a grid.

The model sees what the loader's `etap` protocol builds (ETAP's channel counts and joint normalisation,
raster coordinates), at `--num-steps` steps `--frame-stride` clock frames apart from `--start-frame` (a
recording's clock is ETAP's time base, 47.5 Hz: contract.recording). Our checkpoints and ETAP's
published state dicts (variant "etap") are loaded with weights_only and called as `evaluate` calls
them. Written: DIR/tracks.npz (tracks [N, S, 2] and visible [N, S] in the contract's pixel-centre
coordinates, queries [N, 3] as (t µs, x, y), timestamps_us [S]; no pickled objects) and DIR/tracks.mp4,
each step's events since the previous step with the tracks drawn over them.
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np
import torch

from eventkubric.atomic import atomic_path
from eventkubric.config.devices import DEVICES, torch_device
from eventkubric.contract.etap_time import RASTER_OFFSET
from eventkubric.contract.event_window import EventWindow
from eventkubric.contract.sample_file import open_sample
from eventkubric.contract.schema import ATTR
from eventkubric.errors import InputError
from eventkubric.tracker.checkpoint import checked_checkpoint, load_weights_only
from eventkubric.tracker.config import tracker_config_from_dict
from eventkubric.tracker.etap_model import etap_model_from_state_dict, etap_predictions, is_etap_state_dict
from eventkubric.tracker.evaluate import tracker_predictions
from eventkubric.tracker.variants import build_tracker

Predict = Callable[[torch.nn.Module, dict], tuple[torch.Tensor, torch.Tensor]]
VIDEO_FPS = 8


@dataclass
class LoadedTracker:
    """A checkpoint's model in eval mode, how to call it, and the channels its stacks need."""

    model: torch.nn.Module
    predict: Predict
    variant: str
    channels: int


def load_tracker(path: str | Path) -> LoadedTracker:
    """Our checkpoint or a published ETAP state dict, loaded safely (tracker.checkpoint)."""
    payload = load_weights_only(path)
    if is_etap_state_dict(payload):
        model = etap_model_from_state_dict(payload, str(path))
        return LoadedTracker(model.eval(), etap_predictions, "etap", int(payload["fnet.conv1.weight"].shape[1]))
    state = checked_checkpoint(payload, path)
    cfg = tracker_config_from_dict(state["config"])
    model = build_tracker(cfg.model)
    model.load_state_dict(state["model"])
    predict = etap_predictions if cfg.model.variant == "etap" else tracker_predictions
    return LoadedTracker(model.eval(), predict, cfg.model.variant, cfg.model.in_channels)


def read_queries(path: Path) -> np.ndarray:
    """(t µs, x, y) rows of a text file: 't,x,y' or 't x y' per line, '#' comments."""
    try:
        rows = [line.replace(",", " ").split() for line in path.read_text().splitlines()
                if line.strip() and not line.lstrip().startswith("#")]
        queries = np.array(rows, dtype=np.float64)
    except (OSError, ValueError) as exc:
        raise InputError(f"--queries '{path}': not lines of three numbers 't_us x y' ({exc})") from None
    if queries.ndim != 2 or queries.shape[1] != 3 or not len(queries):
        raise InputError(f"--queries '{path}': expected lines of three numbers 't_us x y'")
    return queries


def grid_queries(size: int, width: int, height: int, t_us: int) -> np.ndarray:
    """A size x size grid of queries at time t_us, spaced evenly inside the image (pixel centres)."""
    xs = (np.arange(size) + 0.5) * width / size - 0.5
    ys = (np.arange(size) + 0.5) * height / size - 0.5
    x, y = np.meshgrid(xs, ys)
    return np.stack([np.full(x.size, float(t_us)), x.ravel(), y.ravel()], axis=1)


def etap_item(sample: Path, channels: int, steps: tuple[int, int, int], num_events: int) -> dict:
    """The loader's etap-protocol item of one sample file; steps: (count, start frame, frame stride)."""
    from eventkubric.loader import EventKubricDataset

    count, start, stride = steps
    dataset = EventKubricDataset(sample.parent, num_steps=count, num_events=num_events, num_bins=channels,
                                 traj_per_sample=1, protocol="etap", start_frame=start, frame_stride=stride,
                                 files=[sample])
    return dataset[0]


def model_queries(queries: np.ndarray, times_us: np.ndarray, width: int, height: int) -> np.ndarray:
    """(t µs, x, y) -> the model's (step, x, y) in raster coordinates: the step nearest each time."""
    x, y = queries[:, 1], queries[:, 2]
    if (x < -0.5).any() or (x > width - 0.5).any() or (y < -0.5).any() or (y > height - 0.5).any():
        raise InputError(f"a query lies outside the {width}x{height} image (pixel centres 0..{width - 1}, "
                         f"0..{height - 1})")
    step = np.abs(queries[:, :1] - times_us[None, :]).argmin(axis=1)
    return np.stack([step, x + RASTER_OFFSET, y + RASTER_OFFSET], axis=1).astype(np.float32)


def predict_tracks(loaded: LoadedTracker, item: dict, queries: np.ndarray, device: torch.device
                   ) -> tuple[np.ndarray, np.ndarray]:
    """Tracks [N, S, 2] (pixel centres) and visible [N, S] of the queries (t µs, x, y) on the item."""
    height, width = item["representations"].shape[-2:]
    steps = model_queries(queries, item["timestamps"].numpy(), width, height)
    batch = {"representations": item["representations"][None].to(device),
             "queries": torch.from_numpy(steps)[None].to(device),
             "track_mask": torch.ones(1, len(steps), device=device)}
    with torch.no_grad():
        tracks, visible = loaded.predict(loaded.model.to(device), batch)
    points = tracks[0].cpu().numpy().transpose(1, 0, 2) - RASTER_OFFSET
    return points.astype(np.float32), visible[0].cpu().numpy().T.astype(bool)


def video_frames(sample: Path, times_us: np.ndarray, points: np.ndarray, visible: np.ndarray, scale: int):
    """Per step, the events since the previous step (one step's span before the first), tracks over them."""
    from eventkubric.dataset.preview import even_sized, track_colours, tracked_frame  # OpenCV: the [gen] extra

    with open_sample(sample) as h5:
        window = EventWindow(h5)
        size = int(h5.attrs[ATTR.height]), int(h5.attrs[ATTR.width])
        colours = track_colours(len(points))
        span = int(times_us[1] - times_us[0]) if len(times_us) > 1 else int(times_us[0])
        for k, stop in enumerate(times_us.tolist()):
            start = int(times_us[k - 1]) if k else max(0, stop - span)
            yield even_sized(tracked_frame(window, (start, stop), size, scale, (points, visible, k), 3, colours))


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("sample", help="a sample file: an imported recording (eventkubric import) or generated")
    parser.add_argument("--checkpoint", required=True,
                        help="RUN/checkpoints/last.pt of eventkubric train, or a published ETAP state dict")
    parser.add_argument("--out", required=True, help="folder for tracks.npz and tracks.mp4")
    where = parser.add_mutually_exclusive_group()
    where.add_argument("--queries", default=None, help="text file of 't_us x y' lines (pixel centres)")
    where.add_argument("--grid", type=int, default=8, help="a GxG grid of queries at the first step (default 8)")
    parser.add_argument("--num-steps", type=int, default=24, help="steps tracked (ETAP: 24)")
    parser.add_argument("--start-frame", type=int, default=12, help="clock frame of the first step (ETAP: 12)")
    parser.add_argument("--frame-stride", type=int, default=3, help="clock frames between steps (ETAP: 3)")
    parser.add_argument("--num-events", type=int, default=400_000, help="events per stack (ETAP: 400000)")
    parser.add_argument("--device", default="auto", choices=DEVICES)
    parser.add_argument("--scale", type=int, default=0, help="video upscaling (0: at least 256 px)")


def run(args: argparse.Namespace) -> int:
    from eventkubric.dataset.preview import write_video  # first: without OpenCV nothing is computed or written

    sample, out = Path(args.sample), Path(args.out)
    if min(args.num_steps, args.frame_stride, args.num_events, args.grid) < 1 or args.start_frame < 1:
        raise InputError("--num-steps, --frame-stride, --num-events, --grid and --start-frame must be >= 1")
    device = torch_device(args.device, "--device")
    loaded = load_tracker(args.checkpoint)
    item = etap_item(sample, loaded.channels, (args.num_steps, args.start_frame, args.frame_stride),
                     args.num_events)
    times = item["timestamps"].numpy()
    height, width = item["representations"].shape[-2:]
    queries = read_queries(Path(args.queries)) if args.queries else grid_queries(args.grid, width, height,
                                                                                 int(times[0]))
    points, visible = predict_tracks(loaded, item, queries, device)
    out.mkdir(parents=True, exist_ok=True)
    with atomic_path(out / "tracks.npz") as tmp, open(tmp, "wb") as handle:
        np.savez(handle, tracks=points, visible=visible, queries=queries, timestamps_us=times)
    scale = args.scale or max(1, 256 // min(height, width))
    count = write_video(video_frames(sample, times, points, visible, scale), out / "tracks.mp4", VIDEO_FPS)
    print(f"tracked {len(queries)} points over {len(times)} steps ({loaded.variant} model) into "
          f"{out / 'tracks.npz'} and {out / 'tracks.mp4'} ({count} frames)")
    return 0
