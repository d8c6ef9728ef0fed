"""`eventkubric bench upsample`: interpolation quality against Blender frames, and throughput.

Quality: a smoke scene is rendered at 2x the frame rate; every odd frame is dropped and rebuilt by each
interpolator from its neighbours (`evaluate_interpolators`). Throughput: the first interval of a
paper-length clip of a smoke scene is rendered at 256^2 and 512^2 at the smoke preset's rate and streamed through `upsample_frames` with each interpolator; the figure
is interpolated frames per second, measured side by side in the same run, plus RIFE's cost per network
pass. Lanes: a 5-frame clip of the same kind streamed by the paper preset's interpolator with one
interval at a time and with one per core (`upsample_frames(lanes=...)`, as gen runs it), alternating,
their wall-time ratio and whether the two streams are bit-identical. Rendering time is excluded from
every figure.
"""

from __future__ import annotations

import copy
import hashlib
import os
import tempfile
import time
from pathlib import Path

import h5py
import hdf5plugin  # noqa: F401  (the sample file's Blosc filter)
import numpy as np
import torch

from eventkubric.bench.interpolator_scores import evaluate_interpolators
from eventkubric.config.devices import torch_device
from eventkubric.config.settings import Config, load_config
from eventkubric.upsample.stream import upsample_frames

INTERPOLATORS = ("rife", "flow", "linear")


def render_frames(cfg: Config, path: Path, size: int, num_frames: int, fps: float, samples: int,
                  seed: int = 0, clip_frames: int | None = None) -> dict:
    """Scene `seed` through stages 1-3 with the given image size, length, rate and quality.

    With `clip_frames`, the scene is sampled and simulated as a clip of that length and only its first
    `num_frames` are rendered: the camera path spans the clip, so this keeps the motion per frame of the
    longer clip (a 2-frame clip would cover the whole path in one frame).
    """
    from eventkubric.generate.chain import Render, SampleKey, Scene, Simulate, run_chain

    cfg = copy.deepcopy(cfg)
    cfg.render.width = cfg.render.height = size
    cfg.render.num_frames, cfg.render.fps = clip_frames or num_frames, fps
    cfg.render.samples, cfg.render.denoise = samples, True
    key = SampleKey(seed, 0)
    simulated = run_chain([Scene(), Simulate()], key, cfg, key)
    if clip_frames is not None:
        simulated, cfg.render.num_frames = simulated.first_frames(num_frames), num_frames
    with h5py.File(path, "w") as h5file:
        render = Render(h5file)
        run_chain([render], simulated, cfg, key)
        return render.timings


def _interpolated_fps(frames: h5py.Group, cfg: Config) -> tuple[int, float]:
    """(interpolated frames, per second) of the whole stream; the rendered frames are not counted."""
    next(upsample_frames(frames, cfg))  # loads the network outside the timing
    start = time.perf_counter()
    total = sum(1 for _ in upsample_frames(frames, cfg))
    seconds = time.perf_counter() - start
    interpolated = total - len(frames["timestamps"])
    return interpolated, round(interpolated / seconds, 2)


# (interpolator, RIFE mode, sub-frame cap): RIFE's per-frame mode costs one network pass per frame, so
# a few frames measure its rate; the others stream the interval's full schedule.
SPEED_RUNS = (("rife", "midpoint", 64), ("flow", "midpoint", 64), ("linear", "midpoint", 64),
              ("rife", "per_frame", 8))


def throughput(cfg: Config, folder: Path, size: int) -> dict[str, float]:
    """Stream one rendered interval at size^2 through every interpolator (and both RIFE modes); the
    interval is the first of a paper-length clip, so it moves as a paper sample's frames do."""
    path = folder / f"speed_{size}.h5"
    render_frames(cfg, path, size, num_frames=2, fps=cfg.render.fps, samples=4,
                  clip_frames=load_config("eventkubric").render.num_frames)
    with h5py.File(path) as f:
        frames = f["frames"]
        result: dict[str, float] = {
            "max_flow_px": round(float(np.linalg.norm(frames["forward_flow"][:], axis=-1).max()), 2)}
        for name, mode, cap in SPEED_RUNS:
            run_cfg = copy.deepcopy(cfg)
            run_cfg.upsample.interpolator, run_cfg.upsample.rife_mode = name, mode
            run_cfg.upsample.max_subframes = cap
            key = f"rife_{mode}" if name == "rife" else name
            result[f"frames_{key}"], result[f"fps_{key}"] = _interpolated_fps(frames, run_cfg)
    return result


def _timed_stream(frames: h5py.Group, cfg: Config, lanes: int) -> tuple[float, str]:
    """(wall seconds, sha256 of every (t, frame)) of the whole stream with `lanes` intervals at once."""
    digest, start = hashlib.sha256(), time.perf_counter()
    for t_us, image in upsample_frames(frames, cfg, lanes=lanes):
        digest.update(np.int64(t_us).tobytes() + image.tobytes())
    return time.perf_counter() - start, digest.hexdigest()


def lanes_speedup(cfg: Config, folder: Path, size: int, repeats: int = 2) -> dict:
    """One interval at a time against one per core, on a 5-frame clip moving as a paper clip's frames do,
    with the paper preset's interpolator; the best of `repeats` alternating runs of each."""
    cores = len(os.sched_getaffinity(0))
    paper = load_config("eventkubric")
    run_cfg = copy.deepcopy(cfg)
    run_cfg.upsample = paper.upsample
    path = folder / f"lanes_{size}.h5"
    render_frames(cfg, path, size, num_frames=5, fps=cfg.render.fps, samples=4,
                  clip_frames=paper.render.num_frames)
    seconds: dict[int, list[float]] = {1: [], cores: []}
    digests: set[str] = set()
    with h5py.File(path) as f:
        for _ in range(repeats):
            for lanes in seconds:
                wall, digest = _timed_stream(f["frames"], run_cfg, lanes)
                seconds[lanes].append(wall)
                digests.add(digest)
    one, many = min(seconds[1]), min(seconds[cores])
    return {"lanes": cores, "interpolator": run_cfg.upsample.interpolator, "one_lane_s": round(one, 2),
            "all_lanes_s": round(many, 2), "speedup": round(one / many, 2), "bit_identical": len(digests) == 1}


def run_benchmark(quick: bool = False) -> dict:
    cfg = load_config("smoke")
    result: dict = {"device": str(torch_device(cfg.upsample.device, "upsample.device")),
                    "torch_threads": torch.get_num_threads(),
                    "rife_mode": cfg.upsample.rife_mode, "rife_scale": cfg.upsample.rife_scale}
    quality_size, quality_frames = (64, 5) if quick else (128, 9)
    with tempfile.TemporaryDirectory(prefix="eventkubric_bench_upsample_") as tmp:
        folder = Path(tmp)
        path = folder / "quality.h5"
        render_frames(cfg, path, quality_size, quality_frames, 2 * cfg.render.fps, samples=16)
        with h5py.File(path) as f:
            scores = evaluate_interpolators(f["frames"], INTERPOLATORS, cfg.upsample)
            result["quality_max_flow_px_at_2x"] = round(
                float(np.linalg.norm(f["frames/forward_flow"][:], axis=-1).max()), 2)
        result["quality_image_size"] = quality_size
        for name, score in scores.items():
            result[f"psnr_db_{name}"] = round(score["psnr_db"], 2)
            result[f"log_luminance_mae_{name}"] = round(score["log_luminance_mae"], 4)
        result["rebuilt_frames"] = scores["rife"]["frames"]
        for size in (256,) if quick else (256, 512):
            for key, value in throughput(cfg, folder, size).items():
                result[f"speed_{size}_{key}"] = value
        for key, value in lanes_speedup(cfg, folder, 64 if quick else 512, repeats=1 if quick else 2).items():
            result[f"lanes_{key}"] = value
    return result
